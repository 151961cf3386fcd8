"""Human impedance estimators (see docs/architecture.md)."""
