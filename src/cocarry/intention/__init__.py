"""Motion-intention predictors (see docs/architecture.md)."""
