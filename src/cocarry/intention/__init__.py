"""Motion-intention predictors: where will the human's hand be ``horizon`` samples from now?

One entry point for the 500 Hz loop (docs/architecture.md)::

    pred = make_predictor("arx-online", horizon=50, dt=0.002)
    pred.reset(x0)
    x_hat = pred.step(x, f)      # (3,) predicted position at t + 50 samples, base frame

Methods (docs/intention.md has the equations, assumptions and measured numbers):

``arx-thesis``  the thesis' ARX (na=5, nb=1, nk=1), batch LS refitted on a sliding window
``arx``         improved ARX: known integrator, scaled SVD least squares (batch, sliding window)
``arx-online``  recursive least squares with forgetting on the velocity increment, O(1)/sample
``narx``        NARX network ``narxnet(1:2, 1:2, 10)``-equivalent (shipped model), closed loop
``sbl``         sparse Bayesian learning (Tipping RVM) NARX of K. Li et al., O(1)/sample
``minjerk``     online minimum-jerk movement fit and extrapolation (``minjerk-rates``: also
                its velocity and acceleration now)
``direct``      direct H-step ridge regression of the displacement on block-averaged velocity
                and force, one model per horizon shared by x, y, z (trained; shipped default)
``mix``         online mixture of hold, cv, damped cv and direct, delayed-feedback weights
``hold``, ``cv`` baselines: hold position, constant velocity
``human-inverse`` the human's intended position from an arm model (its stiffness, damping)
``oracle``, ``oracle-freehand`` the simulation's ground truth (the intended motion sampled by
                the caller; ``cocarry.system.components`` builds them from a scenario)

Every predictor runs in the compiled core (:mod:`cocarry.core.predictor`) except ``sbl``, whose
online step stays Python (the core calls it back).

The thesis' offline protocol (Algorithm 1, Tables 3.2–3.4) is :func:`thesis_protocol` with a
model from :func:`batch_model` (the algorithm as intended); :func:`thesis_protocol_literal` is
the loop exactly as the thesis prints it, which reproduces its tables. The online H-step
protocol is :func:`online_protocol`.
"""

from __future__ import annotations

from .. import DEFAULT_DT
from ..errors import CocarryError
from ._base import OnlinePredictor
from .arx import IMPROVED_ARX, THESIS_ARX, ArxOnline, ARXSpec, BatchARX, WindowedARX, fit_arx
from .baselines import ConstantVelocity, HoldPosition
from .direct import DirectModel, DirectPredictor, MixPredictor, fit_direct, load_direct
from .human_inverse import HumanModelInverse
from .minjerk import MinJerkPredictor, MinJerkRates
from .narx import NarxBatch, NarxNet, NarxPredictor, load_narx, train_narx
from .oracles import FreeHandOracle, IntentionOracle
from .protocols import (
    THESIS_LENGTHS,
    error_stats,
    online_protocol,
    thesis_protocol,
    thesis_protocol_literal,
)
from .sbl import SBLPredictor, sparse_bayes

__all__ = [
    "METHODS",
    "NAMES",
    "PYTHON_ONLY",
    "THESIS_METHODS",
    "ARXSpec",
    "DirectModel",
    "NarxNet",
    "OnlinePredictor",
    "THESIS_LENGTHS",
    "batch_model",
    "error_stats",
    "setting_types",
    "fit_arx",
    "fit_direct",
    "load_direct",
    "load_narx",
    "make_predictor",
    "online_protocol",
    "sparse_bayes",
    "thesis_protocol",
    "thesis_protocol_literal",
    "thesis_tables",
    "train_narx",
]

METHODS = ("arx-thesis", "arx", "arx-online", "narx", "sbl", "minjerk", "direct", "mix", "hold",
           "cv")
"""The methods compared on recordings (position and force only; ``cocarry predict``, the
thesis-prediction experiment)."""

NAMES = METHODS + ("minjerk-rates", "human-inverse", "oracle", "oracle-freehand")
"""Every name :func:`make_predictor` accepts (the oracles need the intended motion as
settings)."""

PYTHON_ONLY = ("sbl",)
"""Predictors whose online step is Python, called back from the compiled cycle (``python``
kind); every other one runs in the core."""

THESIS_METHODS = ("arx-thesis", "arx", "narx")
"""Methods that run under the thesis protocol (:func:`batch_model`)."""


def make_predictor(name: str, horizon: int, dt: float = DEFAULT_DT, **settings) -> OnlinePredictor:
    """An online predictor ``name`` (one of :data:`NAMES`) for ``horizon`` samples ahead.

    ``settings`` go to the method's class (e.g. ``lam=0.99`` for ``arx-online``, ``window=3``
    for ``cv``, ``model=path`` for ``narx``, ``position=…`` for the oracles); unknown settings
    raise :class:`CocarryError`.
    """
    key = str(name).lower()
    try:
        if key == "arx-thesis":
            settings.setdefault("spec", THESIS_ARX)
            settings.setdefault("stable_only", False)  # faithful: no guard
            settings.setdefault("guard", False)        # nor the cv fallback
            return WindowedARX(horizon, dt, name="arx-thesis", **settings)
        if key == "arx":
            settings.setdefault("spec", IMPROVED_ARX)
            return WindowedARX(horizon, dt, name="arx", **settings)
        if key not in _ONLINE_CLASSES:
            raise CocarryError(f"unknown predictor {name!r}; choose from {', '.join(NAMES)}")
        return _ONLINE_CLASSES[key](horizon, dt, **settings)
    except TypeError as exc:
        raise CocarryError(f"predictor {name!r}: bad settings ({exc})") from None


def batch_model(name: str, **settings):
    """A thesis-protocol model (``fit``/``forecast``) for ``arx-thesis``, ``arx`` or ``narx``."""
    key = str(name).lower()
    if key == "arx-thesis":
        return BatchARX(settings.pop("spec", THESIS_ARX), **settings)
    if key == "arx":
        return BatchARX(settings.pop("spec", IMPROVED_ARX), **settings)
    if key == "narx":
        return NarxBatch(**settings)
    raise CocarryError(f"method {name!r} has no thesis-protocol (batch) form; choose from "
                       f"{', '.join(THESIS_METHODS)}")


_ONLINE_CLASSES = {"arx-thesis": WindowedARX, "arx": WindowedARX, "arx-online": ArxOnline,
                   "narx": NarxPredictor, "sbl": SBLPredictor, "minjerk": MinJerkPredictor,
                   "hold": HoldPosition, "cv": ConstantVelocity, "minjerk-rates": MinJerkRates,
                   "human-inverse": HumanModelInverse, "oracle": IntentionOracle,
                   "oracle-freehand": FreeHandOracle, "direct": DirectPredictor,
                   "mix": MixPredictor}
_BATCH_CLASSES = {"arx-thesis": BatchARX, "arx": BatchARX, "narx": NarxBatch}
# arguments fixed by make_predictor / batch_model, not user settings
_NOT_SETTINGS = {"self", "horizon", "dt", "name"}


def setting_types(name: str, protocol: str = "online") -> dict:
    """The settings method ``name`` accepts under ``protocol`` (``'online'``:
    :func:`make_predictor`, ``'thesis'``: :func:`batch_model`) as ``{key: (type, default)}``;
    ``type`` is the annotated type (``bool``, ``int``, ``float``, ``str``, …; ``float | None``
    gives ``(float, type(None))``), or ``None`` for an unannotated setting (e.g. a file path)."""
    import inspect
    import types
    import typing

    key = str(name).lower()
    table = _ONLINE_CLASSES if protocol == "online" else _BATCH_CLASSES
    if key not in table:
        choices = NAMES if protocol == "online" else THESIS_METHODS
        raise CocarryError(f"method {name!r} is not available under the {protocol} protocol; "
                           f"choose from {', '.join(choices)}")
    cls = table[key]
    hints = typing.get_type_hints(cls.__init__)
    out = {}
    for pname, par in inspect.signature(cls.__init__).parameters.items():
        if pname in _NOT_SETTINGS or par.kind in (par.VAR_POSITIONAL, par.VAR_KEYWORD):
            continue
        hint = hints.get(pname)
        if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
            hint = typing.get_args(hint)
        default = None if par.default is par.empty else par.default
        out[pname] = (hint, default)
    return out


def thesis_tables() -> dict:
    """The thesis' published ARX errors (Tables 3.2–3.4), shipped as package data:
    ``{'max_error'|'end_error'|'mean_error': {mjt: {axis: {L: metres}}}}``."""
    import json
    from importlib import resources

    text = resources.files(__package__).joinpath("data/thesis_arx_tables.json").read_text()
    return json.loads(text)


_ = (DirectModel, DirectPredictor, MixPredictor, ArxOnline, ConstantVelocity, HoldPosition,
     MinJerkPredictor, NarxPredictor, SBLPredictor,
     load_narx, NarxNet)
