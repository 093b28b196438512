"""What every depth planner shares before planning (validation, support plane, ...)."""
