"""The sweep's error (the orchestrator's :mod:`orchestrator.exceptions` is not edited here)."""

from __future__ import annotations

from orchestrator.exceptions import OrchestratorError


class SweepError(OrchestratorError):
    """Invalid sweep input (seeds, workers, backend, output folder); exit status 2."""
