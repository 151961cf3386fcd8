"""Admittance control, energy tank, safety limits and joint PD (see docs/architecture.md)."""
