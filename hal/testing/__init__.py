"""Test doubles and the HAL contract suite, shipped with the library so that a second
backend (a real Baxter, another simulator) can prove it behaves as the framework expects."""
