"""Command-line entry points: ``run-task`` and ``task-log``."""
