"""The framework's monitors: collision, deviated, holding, tracking_error."""

from orchestrator.monitors import collision, deviated, holding, tracking_error

__all__ = ["collision", "deviated", "holding", "tracking_error"]
