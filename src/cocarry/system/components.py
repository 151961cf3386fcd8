"""Pluggable parts of the pipeline, chosen by name: intention predictor (or ``none``) and
impedance estimator (or ``constant``).

The predictors and estimators themselves live in :mod:`cocarry.intention` and
:mod:`cocarry.impedance`; this module only turns a scenario's ``name`` + ``settings`` into an
object with the online interface of ``docs/architecture.md`` (for the ground-truth oracles: the
scenario's intended motion sampled on the control grid) and adds the two trivial choices the
pipeline needs when a part is switched off.
"""

from __future__ import annotations

import numpy as np

from ..errors import CocarryError
from ..impedance.base import ConstantImpedance

__all__ = [
    "ConstantImpedance",
    "estimator_names",
    "intended_motion",
    "make_estimator_or_constant",
    "make_predictor_or_none",
    "predictor_names",
]

_ORACLES = ("oracle", "oracle-freehand")


def predictor_names() -> tuple[str, ...]:
    """Every ``[predictor] name`` a scenario accepts: ``none``, the built-in predictors of
    :mod:`cocarry.intention` and the registered ones (``register_predictor``)."""
    from .. import intention

    return ("none", *intention.predictor_names())


def estimator_names() -> tuple[str, ...]:
    """Every ``[estimator] name`` a scenario accepts: ``constant``, the built-in estimators of
    :mod:`cocarry.impedance` and the registered ones (``register_estimator``)."""
    from .. import impedance

    return ("constant", *impedance.estimator_names())


def intended_motion(scenario, dt: float) -> dict:
    """The scenario's intended TCP motion on the control grid, as the oracles take it:
    ``position``, ``velocity``, ``acceleration`` ``(n, 3)`` at ``j dt`` after the motion starts
    (``j = 0 … ceil(T / dt)``, clipped to the path's duration ``T``; zero rates outside
    ``0 < j dt < T``) and the ``start_delay`` [s]. The intended hand and the TCP move by the
    same offsets while the bar keeps its orientation, so these are the TCP's intended ones."""
    path = scenario.intended_path()
    T = float(path.times[-1])
    tau = np.minimum(np.arange(int(np.ceil(T / dt)) + 1) * dt, T)
    moving = ((tau > 0.0) & (tau < T))[:, None]
    return {"position": path.evaluate(tau, order=0),
            "velocity": np.where(moving, path.evaluate(tau, order=1), 0.0),
            "acceleration": np.where(moving, path.evaluate(tau, order=2), 0.0),
            "start_delay": float(scenario["trajectory"]["start_delay"])}


def _kwargs(settings: dict, what: str) -> dict:
    if not isinstance(settings, dict):
        raise CocarryError(f"{what} settings: expected a table, got {settings!r}")
    out = {}
    for k, v in settings.items():
        out[str(k).replace("-", "_")] = np.asarray(v, float) if isinstance(v, list) else v
    return out


_GUARDED = ("arx", "arx-online", "minjerk", "minjerk-rates")
"""Predictors with the cv fallback (``guard`` setting; the scenario's ``predictor.guard``)."""


def _model_path(model: str, scenario) -> str:
    """``predictor.model`` resolved against the scenario file's folder (when it is a file)."""
    from pathlib import Path

    path = Path(model).expanduser()
    src = Path(str(getattr(scenario, "source", "")))
    if not path.is_absolute() and src.suffix == ".toml" and src.is_file():
        path = src.parent / path
    return str(path)


def make_predictor_or_none(name: str, horizon: int, dt: float, settings: dict | None = None,
                           scenario=None):
    """``None`` for ``"none"``, else ``cocarry.intention.make_predictor(name, horizon, dt,
    **settings)``. The ground-truth ``oracle`` / ``oracle-freehand`` take no settings but the
    ``scenario`` (its intended motion, :func:`intended_motion`; the free-hand one also the
    human's initial mass, damping and stiffness); their horizon is at least 1 sample.
    ``human-inverse`` accepts a horizon of 0, every other predictor needs >= 1.

    Every predictor runs in the compiled core except ``sbl``, which is Python-only: the
    compiled cycle calls its online step back (0.4–2.5 ms per sample on average, several ms
    on some; docs/intention.md). ``direct`` / ``mix`` take the scenario's ``predictor.model``
    (a file; empty: the shipped default); the guarded predictors (:data:`_GUARDED`) the
    scenario's ``predictor.guard`` (default off in closed loop) unless their settings give
    ``guard``. Errors (unknown name, bad settings) are
    :class:`CocarryError` naming them."""
    if name == "none":
        if settings:
            raise CocarryError(f"predictor 'none' takes no settings, got {sorted(settings)}")
        return None
    from ..intention import make_predictor

    known = predictor_names()
    if ":" not in str(name) and str(name).lower() not in known:
        raise CocarryError(f"unknown predictor {name!r}; choose from {', '.join(known)} "
                           "(or module:attribute)")
    kwargs = _kwargs(settings or {}, "predictor")
    if scenario is not None and name in _GUARDED and "guard" not in kwargs:
        kwargs["guard"] = bool(scenario["predictor"].get("guard", False))
    model = scenario["predictor"].get("model", "") if scenario is not None else ""
    if model:
        if name not in ("direct", "mix"):
            raise CocarryError(f"predictor.model: only for direct and mix, not {name!r}")
        if "model" in kwargs:
            raise CocarryError("predictor: give the model as predictor.model or in settings, "
                               "not both")
        kwargs["model"] = _model_path(model, scenario)
    if name in _ORACLES:
        if settings:
            raise CocarryError(f"predictor {name!r} takes no settings, got {sorted(settings)}")
        if scenario is None:
            raise CocarryError(f"predictor {name!r} needs the scenario (its intended path)")
        kwargs = intended_motion(scenario, dt)
        if name == "oracle-freehand":
            del kwargs["acceleration"]
            h = scenario["human"]
            kwargs.update(mass=h["mass"], damping=h["damping"], stiffness=h["stiffness"])
        horizon = max(int(horizon), 1)
    elif name != "human-inverse" and horizon < 1:
        raise CocarryError(f"predictor {name!r}: horizon must be >= 1 sample, got {horizon}")
    try:
        return make_predictor(name, horizon, dt, **kwargs)
    except CocarryError:
        raise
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
    from ..impedance import make_estimator

    known = estimator_names()
    if ":" not in str(name) and name not in known:
        raise CocarryError(f"unknown estimator {name!r}; choose from {', '.join(known)} "
                           "(or module:attribute)")
    try:
        return make_estimator(name, dt, **_kwargs(settings or {}, "estimator"))
    except CocarryError:
        raise
    except TypeError as exc:
        raise CocarryError(f"estimator {name!r}: bad settings ({exc})") from None
    except (KeyError, ValueError) as exc:
        raise CocarryError(f"estimator {name!r}: {exc}") from None
