"""The framework's monitors: collision, holding, tracking_error."""

from orchestrator.monitors import collision, holding, tracking_error

__all__ = ["collision", "holding", "tracking_error"]
