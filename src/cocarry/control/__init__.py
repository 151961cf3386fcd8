"""Admittance control, energy tank, safety limits and joint PD (see docs/control.md).

Public names: :class:`AdmittanceController` (eqs. 4.1–4.4), :func:`critically_damped` (eq. 4.5),
:class:`EnergyTank`, :class:`RateLimiter`, :class:`SafetyLimits`, :class:`JointPD`,
:class:`ControlStack` (one 2 ms cycle: admittance + tank + limits + IK + gravity + PD).
"""

from .admittance import AdmittanceController, AdmittanceState, critically_damped
from .safety import SafetyLimits
from .tank import EnergyTank, RateLimiter

__all__ = [
    "AdmittanceController",
    "AdmittanceState",
    "ControlStack",
    "EnergyTank",
    "JointPD",
    "RateLimiter",
    "SafetyLimits",
    "critically_damped",
]


def __getattr__(name):
    # JointPD / ControlStack import MuJoCo models; load them on first use
    if name in ("JointPD", "ControlStack"):
        from . import pd, stack

        return {"JointPD": pd.JointPD, "ControlStack": stack.ControlStack}[name]
    raise AttributeError(name)
