"""The framework's checks: holding, released, placed, upright, poured, spilled."""

from orchestrator.checks import holding, placed, poured, released, spilled, upright

__all__ = ["holding", "placed", "poured", "released", "spilled", "upright"]
