"""Pluggable parts of the pipeline, chosen by name: intention predictor (or ``none``) and
impedance estimator (or ``constant``).

The predictors and estimators themselves live in :mod:`cocarry.intention` and
:mod:`cocarry.impedance`; this module only turns a scenario's ``name`` + ``settings`` into an
object with the online interface of ``docs/architecture.md`` and adds the two trivial choices
the pipeline needs when a part is switched off.
"""

from __future__ import annotations

import numpy as np

from ..errors import CocarryError

__all__ = [
    "ConstantImpedance",
    "make_estimator_or_constant",
    "make_predictor_or_none",
]


class ConstantImpedance:
    """The ``constant`` estimator: the pipeline keeps the scenario's admittance values."""

    name = "constant"

    def reset(self) -> None:
        """Nothing to reset."""

    def step(self, x, f):
        """Always ``None`` (no estimate: use the configured admittance)."""
        return None


def _kwargs(settings: dict, what: str) -> dict:
    if not isinstance(settings, dict):
        raise CocarryError(f"{what} settings: expected a table, got {settings!r}")
    out = {}
    for k, v in settings.items():
        out[str(k).replace("-", "_")] = np.asarray(v, float) if isinstance(v, list) else v
    return out


def make_predictor_or_none(name: str, horizon: int, dt: float, settings: dict | None = None):
    """``None`` for ``"none"``, else ``cocarry.intention.make_predictor(name, horizon, dt,
    **settings)``. Errors (unknown name, bad settings) are :class:`CocarryError` naming them."""
    if name == "none":
        if settings:
            raise CocarryError(f"predictor 'none' takes no settings, got {sorted(settings)}")
        return None
    try:
        from ..intention import make_predictor
    except ImportError:
        raise CocarryError(f"unknown predictor {name!r}: this build has no intention "
                           "predictors (cocarry.intention.make_predictor is missing); use "
                           "name = \"none\"") from None
    if horizon < 1:
        raise CocarryError(f"predictor {name!r}: horizon must be >= 1 sample, got {horizon}")
    try:
        return make_predictor(name, horizon, dt, **_kwargs(settings or {}, "predictor"))
    except TypeError as exc:
        raise CocarryError(f"predictor {name!r}: bad settings ({exc})") from None
    except (KeyError, ValueError) as exc:
        raise CocarryError(f"predictor {name!r}: {exc}") from None


def make_estimator_or_constant(name: str, dt: float, settings: dict | None = None):
    """:class:`ConstantImpedance` for ``"constant"``, else
    ``cocarry.impedance.make_estimator(name, dt, **settings)``."""
    if name == "constant":
        if settings:
            raise CocarryError(f"estimator 'constant' takes no settings, got {sorted(settings)}")
        return ConstantImpedance()
    try:
        from ..impedance import make_estimator
    except ImportError:
        raise CocarryError(f"unknown estimator {name!r}: this build has no impedance "
                           "estimators (cocarry.impedance.make_estimator is missing); use "
                           "name = \"constant\"") from None
    try:
        return make_estimator(name, dt, **_kwargs(settings or {}, "estimator"))
    except TypeError as exc:
        raise CocarryError(f"estimator {name!r}: bad settings ({exc})") from None
    except (KeyError, ValueError) as exc:
        raise CocarryError(f"estimator {name!r}: {exc}") from None
