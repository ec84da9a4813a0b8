"""Settings for the whole test suite: property tests are derandomised (the same examples
on every run and machine; hypothesis' database is not used)."""

from hypothesis import settings

settings.register_profile("derandomized", derandomize=True, database=None)
settings.load_profile("derandomized")
