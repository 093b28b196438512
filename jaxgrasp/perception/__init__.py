"""What every depth planner shares before planning (validation, support plane, ...)."""

__all__: list[str] = []
