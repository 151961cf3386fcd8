"""The full co-carrying loop, scenarios and metrics (see docs/architecture.md)."""
