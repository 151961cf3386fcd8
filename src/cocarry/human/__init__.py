"""The simulated human arm: ground-truth impedance and intention (see docs/architecture.md)."""
