"""Human impedance estimators (thesis §3.3) and the perturbation probe.

``make_estimator(name, dt=0.002, **settings)`` builds an online object with ``reset()`` and
``step(x, f) -> ImpedanceEstimate`` (see ``docs/architecture.md`` and ``docs/impedance.md``):

=====================  ==========================================================================
``variable-damping``   Bitz et al. damping law (eq. 3.31) + critically damped stiffness (eq. 3.35)
``iefd``               windowed IEFD, three-parameter model (eq. 3.33)
``iefd5``              windowed IEFD, five-parameter model of Fu et al. (eq. 3.29)
``bayes``              Yu et al. recursive Bayesian stiffness (eqs. 3.18–3.28)
``online``             dual-bank RLS on band-passed signals (needs motion above ~3 Hz: a probe)
=====================  ==========================================================================

Batch: :func:`estimate` runs a method over a :class:`~cocarry.trajectories.Trajectory` and
returns an :class:`ImpedanceTrack` (estimates over time and the final estimate; for ``iefd`` /
``iefd5`` the final estimate is the fit over the whole record, :func:`iefd`).
"""

from __future__ import annotations

from .. import DEFAULT_DT
from ..errors import CocarryError
from .base import CausalFilter, ImpedanceEstimate, ImpedanceTrack
from .bayes import BayesStiffness
from .iefd import IEFDFit, IEFDWindowed, fits_to_estimate, iefd, mscohere, tfestimate, validate
from .online import OnlineRLS
from .plugin import ObjectEstimator, as_online_estimator
from .probing import KINDS as PROBE_KINDS
from .probing import Probe, probe
from .variable_damping import (
    TABLE_3_8,
    VariableDamping,
    critically_damped_stiffness,
    damping_law,
    user_intent,
)

__all__ = [
    "ENTRY_POINTS",
    "METHODS",
    "PROBE_KINDS",
    "TABLE_3_8",
    "BayesStiffness",
    "CausalFilter",
    "IEFDFit",
    "IEFDWindowed",
    "ImpedanceEstimate",
    "ImpedanceTrack",
    "ObjectEstimator",
    "OnlineRLS",
    "Probe",
    "VariableDamping",
    "as_online_estimator",
    "critically_damped_stiffness",
    "damping_law",
    "estimate",
    "estimator_names",
    "iefd",
    "make_estimator",
    "mscohere",
    "probe",
    "register_estimator",
    "tfestimate",
    "user_intent",
    "validate",
]

METHODS = ("variable-damping", "iefd", "iefd5", "bayes", "online")

_REGISTERED: dict = {}
ENTRY_POINTS = "cocarry.estimators"
"""The entry-point group under which an installed package declares estimator factories."""


def register_estimator(name: str, factory) -> None:
    """Make ``name`` an estimator of :func:`make_estimator` (and so of a scenario's
    ``[estimator] name``): ``factory(dt, **settings)`` returns an object with the online
    interface (``reset()``, ``step(x, f) -> ImpedanceEstimate | None``;
    :mod:`cocarry.impedance.plugin`). Registering a name again replaces the factory; a built-in
    name cannot be taken."""
    from .._plugins import registration_key

    _REGISTERED[registration_key("estimator", name, factory, (*METHODS, "constant"))] = factory


def estimator_names() -> tuple[str, ...]:
    """Every name :func:`make_estimator` accepts: :data:`METHODS`, the registered ones and
    those of installed packages (entry-point group ``cocarry.estimators``); also any
    ``module:attribute`` naming a factory."""
    from .._plugins import entry_point_names

    return METHODS + tuple(_REGISTERED) + entry_point_names(ENTRY_POINTS)


def make_estimator(name: str, dt: float = DEFAULT_DT, **settings):
    """An online estimator by name (see the module docstring) or a user's factory
    ``factory(dt, **settings)``: registered (:func:`register_estimator`), named
    ``module:attribute`` or declared under the entry-point group ``cocarry.estimators``;
    ``settings`` go to its class or factory.

    Unknown settings raise :class:`CocarryError` naming the key and listing the valid ones.
    """
    import inspect

    from .._plugins import find_factory

    factory = None if name in METHODS else find_factory(str(name), _REGISTERED, ENTRY_POINTS,
                                                        "estimator")
    if factory is not None:
        try:
            obj = factory(dt, **settings)
        except TypeError as exc:
            raise CocarryError(f"bad settings for {name}: {exc}") from None
        return as_online_estimator(obj, dt, name=name)

    classes = {"variable-damping": (VariableDamping, {}), "iefd": (IEFDWindowed, {"model": "3"}),
               "iefd5": (IEFDWindowed, {"model": "5"}), "bayes": (BayesStiffness, {}),
               "online": (OnlineRLS, {})}
    if name not in classes:
        raise CocarryError(f"method: expected one of {', '.join(estimator_names())}, got "
                           f"{name!r}")
    cls, fixed = classes[name]
    valid = [p for p in inspect.signature(cls.__init__).parameters
             if p not in ("self", "dt", *fixed)]
    bad = sorted(set(settings) - set(valid))
    if bad:
        raise CocarryError(f"bad settings for {name}: {', '.join(map(repr, bad))} not accepted; "
                           f"valid: {', '.join(valid)}")
    try:
        return cls(dt=dt, **fixed, **settings)
    except TypeError as exc:     # e.g. a wrong-typed value the class did not validate itself
        raise CocarryError(f"bad settings for {name}: {exc}; valid: {', '.join(valid)}") from None


def estimate(traj, method: str, **settings) -> ImpedanceTrack:
    """Run ``method`` over a trajectory (position + force, uniformly sampled).

    ``method``: one of :data:`METHODS` or a user's estimator (registered, ``module:attribute``,
    an entry point of ``cocarry.estimators``; its online steps over the record).
    ``variable-damping`` calibrates ``(ẋẍ)max/min`` on the data unless ``p_max``/``p_min`` are
    given. For ``iefd``/``iefd5`` the track is the windowed estimate (``window``, ``hop``;
    ``track=False`` skips it) and the final estimate the whole-record fit (other ``settings`` go
    to :func:`iefd`).
    """
    from .base import check_xf

    if method not in METHODS:
        if method not in estimator_names() and ":" not in str(method):
            raise CocarryError(f"method: expected one of {', '.join(estimator_names())} or "
                               f"module:attribute, got {method!r}")
        return _estimate_own(traj, method, **settings)
    t, x, f, dt = check_xf(traj, need_force=method != "variable-damping")
    if method == "variable-damping":
        calibrate = "p_max" not in settings and "p_min" not in settings
        return VariableDamping(dt=dt, **settings).run(traj, calibrate=calibrate)
    if method in ("iefd", "iefd5"):
        model = "3" if method == "iefd" else "5"
        win = {k: settings.pop(k) for k in ("window", "hop") if k in settings}
        want_track = settings.pop("track", True)
        rel_std = settings.pop("rel_std", 0.10)
        fits = iefd(traj, model=model, **settings)
        final = fits_to_estimate(fits)
        if want_track and traj.duration >= 1.5 * win.get("window", 4.0):
            track = IEFDWindowed(dt=dt, model=model, **win, **{
                k: v for k, v in settings.items() if k != "min_motion"}).run(traj)
        else:
            track = ImpedanceTrack.from_steps(method, t[-1:], [final])
        track.final = final
        track.info["fits"] = fits
        warn = []
        for ax, ft in zip("xyz", fits, strict=True):
            if ft is None:
                warn.append(f"axis {ax}: no motion, not fitted")
            elif not ft.ok:
                warn.append(f"axis {ax}: " + ft.info.get(
                    "reason", "fewer than 3 coherent bins in the band — no excitation of the "
                              "arm (probe) found"))
            elif min(ft.mass, ft.damping, ft.stiffness) <= 1e-9:
                warn.append(f"axis {ax}: a parameter is at its lower bound 0 — the data do not "
                            "support the arm model there")
        track.info["warnings"] = warn
        if model == "3":
            _judge(track, x, dt, rel_std)
        return track
    est = make_estimator(method, dt=dt, **settings)
    steps = [est.step(xk, fk) for xk, fk in zip(x, f, strict=True)]
    track = ImpedanceTrack.from_steps(method, t, steps)
    if method == "bayes":
        half = len(x) // 2
        second = make_estimator(method, dt=dt, **settings)
        for xk, fk in zip(x[half:], f[half:], strict=True):
            second.step(xk, fk)
        first = steps[half - 1] if half >= 1 else None
        track.info["warnings"] = _bayes_warnings(x, f, track.final, first, second.estimate())
    if method == "online":
        track.final = est.estimate(fresh=True)
        track.info["changes_detected"] = est.changes
        raw, raw_std = est.raw()
        track.info["warnings"] = _online_warnings(raw, raw_std, est.excited())
        _judge(track, x, dt, 0.10)
    return track


def _estimate_own(traj, method: str, **settings) -> ImpedanceTrack:
    """:func:`estimate` for a user's estimator (registered, ``module:attribute`` or an entry
    point): its online steps over the record; a step without an estimate (``None``, or a
    missing mass/damping/stiffness) is NaN in the track; the final estimate is the last step's
    (no standard deviations)."""
    import numpy as np

    from .base import check_xf

    t, x, f, dt = check_xf(traj)
    est = make_estimator(method, dt=dt, **settings)
    est.reset()
    nan = np.full(3, np.nan)
    steps = []
    for xk, fk in zip(x, f, strict=True):
        e = est.step(xk, fk)
        steps.append(ImpedanceEstimate(*(
            nan if e is None or getattr(e, k, None) is None
            else np.asarray(getattr(e, k), float) for k in ("mass", "damping", "stiffness"))))
    track = ImpedanceTrack.from_steps(method, t, steps)
    track.info["warnings"] = [] if any(np.isfinite(s.damping).any() for s in steps) else [
        "the estimator gave no estimate"]
    return track


def _judge(track, x, dt, rel_std) -> None:
    """Final estimate: null (with reason) the parameters the data do not determine."""
    from .determinability import judge

    if len(x) < 64:
        return
    final, undetermined, bands = judge(track.final, x, dt, rel_std)
    track.final = final
    track.info["undetermined"] = undetermined
    track.info["excited_band"] = {ax: None if b is None else list(b["band"])
                                  for ax, b in zip("xyz", bands, strict=True)}
    for ax, d in undetermined.items():
        track.info.setdefault("warnings", []).extend(f"axis {ax}: {r}" for r in d.values())


def _bayes_warnings(x, f, final, first, second, min_r2: float = 0.5) -> list[str]:
    """Is the Bayes interval ``μ ± σ`` credible on these data?

    The posterior is conditioned on the model ``f = K (x_h − x)`` with a still intention and
    Gaussian observations of known ``sigma``; on a moving human with damping and mass that model
    is wrong and ``σ`` still shrinks like ``1/√n`` (``docs/impedance.md``). Three checks, per
    axis: (1) the model's share of the force variance, ``R² = 1 − var(f + μ x) / var(f)`` (≈ 1 for
    a spring at a still intention, negative on the simulated moving humans even with the true
    K), below ``min_r2``; (2) a negative stiffness beyond 3σ; (3) the two halves of the record
    giving intervals more than 3σ apart.
    """
    import numpy as np

    out = []
    mu, sd = final.stiffness, final.stiffness_std
    with np.errstate(invalid="ignore", divide="ignore"):
        r2 = 1.0 - np.var(f + mu * x, axis=0) / np.var(f, axis=0)
    for j, ax in enumerate("xyz"):
        head = f"axis {ax}: bayes stiffness {mu[j]:.4g} ± {sd[j]:.2g} N/m is not credible"
        if np.isfinite(r2[j]) and r2[j] < min_r2:
            out.append(f"{head}: its model f = K (x_h − x) with a still intention explains "
                       f"R² = {r2[j]:.2g} of the force variance (< {min_r2}); with damping, mass "
                       "or a moving intention Δf/Δx is not K and the interval only reflects the "
                       "number of samples — use 'online' or 'iefd' with a probe")
        if mu[j] + 3 * sd[j] < 0:
            out.append(f"{head}: negative stiffness")
        if first is not None:
            d = abs(first.stiffness[j] - second.stiffness[j])
            s = np.hypot(first.stiffness_std[j], second.stiffness_std[j])
            if d > 3 * s:
                out.append(f"{head}: the two halves of the record give "
                           f"{first.stiffness[j]:.4g} ± {first.stiffness_std[j]:.2g} and "
                           f"{second.stiffness[j]:.4g} ± {second.stiffness_std[j]:.2g}")
    return out


def _online_warnings(raw, raw_std, excited) -> list[str]:
    out = []
    for j, ax in enumerate("xyz"):
        if not excited[j]:
            out.append(f"axis {ax}: no motion in the estimation band (3-40 Hz): the prior is "
                       "reported — was a probe running?")
            continue
        for i, name in enumerate(("mass", "damping", "stiffness")):
            if raw[j, i] < -3 * raw_std[j, i]:
                out.append(f"axis {ax}: {name} estimate is negative ({raw[j, i]:.3g} ± "
                           f"{raw_std[j, i]:.2g}), reported as 0: the force does not look like "
                           "an arm reacting to the motion (no probe? motion caused by the "
                           "force, e.g. a free-drive robot?)")
    return out
