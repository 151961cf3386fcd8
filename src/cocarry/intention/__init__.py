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
from .plugin import ObjectPredictor, as_online_predictor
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
    "ENTRY_POINTS",
    "ObjectPredictor",
    "OnlinePredictor",
    "as_online_predictor",
    "predictor_names",
    "register_predictor",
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


_REGISTERED: dict = {}
ENTRY_POINTS = "cocarry.predictors"
"""The entry-point group under which an installed package declares predictor factories."""


def register_predictor(name: str, factory) -> None:
    """Make ``name`` a predictor of :func:`make_predictor` (and so of a scenario's
    ``[predictor] name``, ``cocarry.system.run_scenario``): ``factory(horizon, dt, **settings)``
    returns an object with the online interface (``horizon``, ``reset(x0)``, ``step(x, f) ->
    x_hat``; :mod:`cocarry.intention.plugin`). Its own ``horizon`` is the one the pipeline
    uses. Registering a name again replaces the factory; a built-in name cannot be taken."""
    from .._plugins import registration_key

    _REGISTERED[registration_key("predictor", str(name).lower(), factory,
                                 (*NAMES, "none"))] = factory


def predictor_names() -> tuple[str, ...]:
    """Every name :func:`make_predictor` accepts: :data:`NAMES`, the registered ones and those
    of installed packages (entry-point group ``cocarry.predictors``); also any
    ``module:attribute`` naming a factory."""
    from .._plugins import entry_point_names

    return NAMES + tuple(_REGISTERED) + entry_point_names(ENTRY_POINTS)


def make_predictor(name: str, horizon: int, dt: float = DEFAULT_DT, **settings) -> OnlinePredictor:
    """An online predictor ``name`` (one of :func:`predictor_names`) for ``horizon`` samples
    ahead.

    ``settings`` go to the method's class (e.g. ``lam=0.99`` for ``arx-online``, ``window=3``
    for ``cv``, ``model=path`` for ``narx``, ``position=…`` for the oracles) or to a user's
    factory ``factory(horizon, dt, **settings)``: registered (:func:`register_predictor`),
    named ``module:attribute`` (e.g. ``"mylab.predictors:KalmanCA"``) or declared by an
    installed package under the entry-point group ``cocarry.predictors``. Unknown settings
    raise :class:`CocarryError`.
    """
    from .._plugins import find_factory

    key = str(name) if ":" in str(name) else str(name).lower()
    factory = None if key in NAMES else find_factory(key, _REGISTERED, ENTRY_POINTS, "predictor")
    if factory is not None:
        try:
            obj = factory(horizon, dt, **settings)
        except TypeError as exc:
            raise CocarryError(f"predictor {name!r}: bad settings ({exc})") from None
        return as_online_predictor(obj, dt, name=key)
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
            raise CocarryError(f"unknown predictor {name!r}; choose from "
                               f"{', '.join(predictor_names())}")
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
    gives ``(float, type(None))``), or ``None`` for an unannotated setting (e.g. a file path).
    A user's predictor (:func:`register_predictor`, ``module:attribute``, an entry point) has
    the keyword parameters of its factory (a class: of its ``__init__``) after ``horizon``,
    ``dt`` (an unannotated one with a number default takes the default's type)."""
    import inspect
    import types
    import typing

    from .._plugins import find_factory

    key = str(name) if ":" in str(name) else str(name).lower()
    table = _ONLINE_CLASSES if protocol == "online" else _BATCH_CLASSES
    if key in table:
        target = table[key].__init__
    else:
        factory = (find_factory(key, _REGISTERED, ENTRY_POINTS, "predictor")
                   if protocol == "online" and key not in NAMES else None)
        if factory is None:
            choices = predictor_names() if protocol == "online" else THESIS_METHODS
            raise CocarryError(f"method {name!r} is not available under the {protocol} "
                               f"protocol; choose from {', '.join(choices)}")
        target = factory.__init__ if isinstance(factory, type) else factory
    try:
        hints = typing.get_type_hints(target)
    except Exception:                   # noqa: BLE001 - a user's unresolvable annotation
        hints = {}
    out = {}
    for pname, par in inspect.signature(target).parameters.items():
        if pname in _NOT_SETTINGS or par.kind in (par.VAR_POSITIONAL, par.VAR_KEYWORD):
            continue
        hint = hints.get(pname)
        if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
            hint = typing.get_args(hint)
        default = None if par.default is par.empty else par.default
        if hint is None and key not in table and isinstance(default, bool | int | float):
            hint = type(default)        # a user's unannotated setting: typed by its default
        out[pname] = (hint, default)
    return out


def thesis_tables() -> dict:
    """The thesis' published ARX errors (Tables 3.2–3.4), shipped as package data:
    ``{'max_error'|'end_error'|'mean_error': {mjt: {axis: {L: metres}}}}``."""
    import json
    from importlib import resources

    text = resources.files(__package__).joinpath("data/thesis_arx_tables.json").read_text()
    return json.loads(text)


_ = (ObjectPredictor, DirectModel, DirectPredictor, MixPredictor, ArxOnline, ConstantVelocity,
     HoldPosition, MinJerkPredictor, NarxPredictor, SBLPredictor, load_narx, NarxNet)
