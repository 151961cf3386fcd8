"""What every impedance estimator of the core shares: its kinds, parameter header and output.

An estimator is a pair of float64 arrays, parameters ``p`` and state ``s`` (:mod:`.layout`),
stepped by :func:`cocarry.core.estimator.estimator_step`. Every estimator's parameter layout
starts with :data:`HEADER`; every step writes :data:`OUT`.
"""

from __future__ import annotations

from .layout import Layout

__all__ = ["HEADER", "KIND", "OUT"]

KIND = {"constant": 0, "variable-damping": 1, "online": 2, "python": 9}
"""Dispatcher codes (``p[HEADER.ix.kind]``); ``constant`` gives no estimate (the controller keeps
its configured admittance); ``python`` calls a Python object back."""

HEADER = Layout("estimator", kind=1, dt=1)
"""The first fields of every estimator's parameter array."""

OUT = Layout("estimator.out", valid=1, mass=3, damping=3, stiffness=3, mass_std=3,
             damping_std=3, stiffness_std=3, has_std=1)
"""One step's output: ``valid`` = 1 when there is an estimate (0: keep the configured
admittance); per-axis ``mass`` [kg], ``damping`` [N·s/m], ``stiffness`` [N/m] (base frame);
their standard deviations when ``has_std`` = 1."""
