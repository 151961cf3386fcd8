"""The simulated human arm: ground-truth impedance and intention (see docs/impedance.md)."""

from .arm import RANGES, HumanArm, Intention, ParameterChange, as_matrix
from .coupling import HumanCoupling
from .interaction import simulate_interaction, task_intention

__all__ = ["RANGES", "HumanArm", "HumanCoupling", "Intention", "ParameterChange", "as_matrix",
           "simulate_interaction", "task_intention"]
