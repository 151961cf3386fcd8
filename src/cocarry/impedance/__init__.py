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
    "METHODS",
    "PROBE_KINDS",
    "TABLE_3_8",
    "BayesStiffness",
    "CausalFilter",
    "IEFDFit",
    "IEFDWindowed",
    "ImpedanceEstimate",
    "ImpedanceTrack",
    "OnlineRLS",
    "Probe",
    "VariableDamping",
    "critically_damped_stiffness",
    "damping_law",
    "estimate",
    "iefd",
    "make_estimator",
    "mscohere",
    "probe",
    "tfestimate",
    "user_intent",
    "validate",
]

METHODS = ("variable-damping", "iefd", "iefd5", "bayes", "online")


def make_estimator(name: str, dt: float = DEFAULT_DT, **settings):
    """An online estimator by name (see the module docstring); ``settings`` go to its class."""
    if name == "variable-damping":
        return VariableDamping(dt=dt, **settings)
    if name == "iefd":
        return IEFDWindowed(dt=dt, model="3", **settings)
    if name == "iefd5":
        return IEFDWindowed(dt=dt, model="5", **settings)
    if name == "bayes":
        return BayesStiffness(dt=dt, **settings)
    if name == "online":
        return OnlineRLS(dt=dt, **settings)
    raise CocarryError(f"method: expected one of {', '.join(METHODS)}, got {name!r}")


def estimate(traj, method: str, **settings) -> ImpedanceTrack:
    """Run ``method`` over a trajectory (position + force, uniformly sampled).

    ``variable-damping`` calibrates ``(ẋẍ)max/min`` on the data unless ``p_max``/``p_min`` are
    given. For ``iefd``/``iefd5`` the track is the windowed estimate (``window``, ``hop``;
    ``track=False`` skips it) and the final estimate the whole-record fit (other ``settings`` go
    to :func:`iefd`).
    """
    from .base import check_xf

    if method not in METHODS:
        raise CocarryError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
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
    if method == "online":
        track.final = est.estimate(fresh=True)
        track.info["changes_detected"] = est.changes
        raw, raw_std = est.raw()
        track.info["warnings"] = _online_warnings(raw, raw_std, est.excited())
        _judge(track, x, dt, 0.10)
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
