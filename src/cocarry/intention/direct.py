"""``direct`` (a direct H-step ridge regression) and ``mix`` (an online mixture of experts).

The models and their online steps are compiled (:mod:`cocarry.core.pred_direct`, equations
there). This module fits them and owns the model file:

* :func:`fit_direct` — per horizon ``H``, the displacement ``x(t + H) − x(t)`` of every axis of
  every training recording regressed on the block-averaged velocity and force features of the
  same axis (computed by the core's own step, :func:`~cocarry.core.pred_direct.
  direct_features_run`), one set of coefficients shared by x, y and z, columns scaled to unit
  RMS, ridge-regularised, no intercept. The ridge is chosen by blocked 5-fold cross-validation
  *within* the training data (contiguous fifths of every recording). The mixture's prior, each
  expert's mean squared error on the training data, is stored with it (``direct`` in-sample).
* :class:`DirectModel` — the fitted coefficients for a set of horizons at one sample time,
  saved as a small ``.npz`` (:meth:`DirectModel.save` / :func:`load_direct`).
* :class:`DirectPredictor` (``direct``) and :class:`MixPredictor` (``mix``).

The shipped default model (``data/direct_default.npz``) was trained on the project's own
simulated humans (closed-loop simulations of the human arm model carrying the bar with the
robot, 500 Hz; the TCP position and the controller's force are what the predictor sees):
``cocarry train-predictor --simulated --out src/cocarry/intention/data/direct_default.npz``.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path

import numpy as np

from .. import DEFAULT_DT
from .._validation import positive
from ..core import pred_direct as core
from ..errors import CocarryError, DataFormatError
from ._base import OnlinePredictor, check_horizon, check_pair

__all__ = ["DEFAULT_EDGES_S", "EXPERT_SETS", "DirectModel", "DirectPredictor", "MixPredictor",
           "fit_direct", "load_direct", "default_model_path"]

DEFAULT_EDGES_S = (0.0, 0.04, 0.1, 0.2, 0.4, 0.8)
"""Default window edges [s] of the block averages (0.8 s back; 40 samples at 50 Hz)."""
FORMAT_VERSION = 1
RIDGE_GRID = tuple(10.0 ** k for k in range(-5, 3))
"""Ridge strengths tried (relative to the number of rows; columns have unit RMS)."""


EXPERT_SETS = {
    "basic": ("hold", "cv", "damped"),
    "direct": ("hold", "cv", "damped", "direct"),
    "all": ("hold", "cv", "damped", "direct", "cv+direct"),
}
"""The candidate expert sets of ``mix`` (``experts=`` a name here or a list of expert names):
``basic`` needs no model, ``direct`` adds the direct model, ``all`` also the average of ``cv``
and ``direct``."""


def _expert_mask(experts, has_model: bool) -> np.ndarray:
    if experts is None:
        experts = "all" if has_model else "basic"
    if isinstance(experts, str):
        key = experts.strip().lower()
        experts = EXPERT_SETS[key] if key in EXPERT_SETS else experts.replace(",", " ").split()
    names = list(experts)
    bad = [e for e in names if e not in core.EXPERTS]
    if bad or not names:
        raise CocarryError(f"experts: unknown {', '.join(map(repr, bad)) or 'empty set'}; "
                           f"choose a set ({', '.join(EXPERT_SETS)}) or names from "
                           f"{', '.join(core.EXPERTS)}")
    if not has_model and {"direct", "cv+direct"} & set(names):
        raise CocarryError("experts: direct and cv+direct need a model (model='none' given)")
    return np.array([1.0 if e in names else 0.0 for e in core.EXPERTS])


def default_model_path() -> Path:
    """The shipped default model (trained on simulated humans at 500 Hz)."""
    return Path(str(resources.files(__package__).joinpath("data/direct_default.npz")))


class DirectModel:
    """Fitted ``direct`` coefficients for several horizons at one sample time.

    Attributes: ``dt`` [s]; ``edges`` ``(m + 1,)`` window edges [samples]; ``horizons``
    ``(k,)`` [samples]; ``coef`` ``(k, 2 m)`` (velocity blocks [s], then force blocks [m/N]);
    ``zero_force`` (the first sample's force is an offset); ``ridge`` ``(k,)`` the chosen
    strengths; ``prior`` ``(k, 4)`` each mixture expert's (:data:`EXPERTS`) mean
    squared 3-D error on the training data [m²]; ``damping_time`` [s] of the damped-cv expert;
    ``meta`` (how it was made)."""

    def __init__(self, dt, edges, horizons, coef, zero_force=True, ridge=None, prior=None,
                 damping_time=0.5, meta=None):
        self.dt = positive(dt, "dt")
        self.edges = np.asarray(edges, dtype=int)
        self.horizons = np.asarray(horizons, dtype=int)
        self.coef = np.asarray(coef, dtype=float)
        m = len(self.edges) - 1
        if m < 1 or self.edges[0] != 0 or np.any(np.diff(self.edges) <= 0):
            raise CocarryError(f"direct model: edges must start at 0 and increase, got "
                               f"{self.edges.tolist()}")
        k = len(self.horizons)
        if self.coef.shape != (k, 2 * m) or not np.all(np.isfinite(self.coef)):
            raise CocarryError(f"direct model: coef must be finite ({k}, {2 * m}), got "
                               f"{self.coef.shape}")
        self.zero_force = bool(zero_force)
        self.ridge = np.zeros(k) if ridge is None else np.asarray(ridge, dtype=float)
        self.prior = (np.full((k, core.N_EXP), np.nan) if prior is None
                      else np.asarray(prior, dtype=float))
        if self.prior.shape != (k, core.N_EXP):
            raise CocarryError(f"direct model: prior must be ({k}, {core.N_EXP}), got "
                               f"{self.prior.shape}")
        self.damping_time = positive(damping_time, "damping_time")
        self.meta = dict(meta or {})

    def row(self, horizon: int, dt: float) -> int:
        """The row of ``horizon`` (samples) for sample time ``dt``; a one-line error if the
        model was trained at another sample time or without that horizon."""
        if not math.isclose(dt, self.dt, rel_tol=1e-6):
            raise CocarryError(f"direct model: trained at dt = {self.dt:g} s, used at dt = "
                               f"{dt:g} s (train one at this rate: cocarry train-predictor, "
                               "or --train FILE)")
        hits = np.flatnonzero(self.horizons == horizon)
        if not len(hits):
            raise CocarryError(f"direct model: no horizon {horizon} (has "
                               f"{', '.join(map(str, self.horizons.tolist()))}); retrain with "
                               f"--horizons including {horizon}")
        return int(hits[0])

    def save(self, path) -> Path:
        """Write the model as ``.npz`` (creates the folder)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as fh:
            np.savez_compressed(fh, format_version=FORMAT_VERSION, dt=self.dt, edges=self.edges,
                                horizons=self.horizons, coef=self.coef,
                                zero_force=self.zero_force, ridge=self.ridge, prior=self.prior,
                                damping_time=self.damping_time,
                                meta=json.dumps(self.meta, sort_keys=True))
        return path

    def __repr__(self) -> str:
        return (f"DirectModel(dt={self.dt:g}, edges={self.edges.tolist()}, "
                f"horizons={self.horizons.tolist()})")


def load_direct(path) -> DirectModel:
    """Read a model written by :meth:`DirectModel.save`; a malformed file is a
    :class:`DataFormatError` naming it."""
    path = Path(path)
    if not path.is_file():
        raise CocarryError(f"{path}: direct model file not found")
    try:
        with np.load(path, allow_pickle=False) as z:
            if int(z["format_version"]) != FORMAT_VERSION:
                raise DataFormatError(f"{path}: direct model format {int(z['format_version'])}"
                                      f", expected {FORMAT_VERSION}")
            return DirectModel(float(z["dt"]), z["edges"], z["horizons"], z["coef"],
                               bool(z["zero_force"]), z["ridge"], z["prior"],
                               float(z["damping_time"]), json.loads(str(z["meta"])))
    except CocarryError:
        raise
    except Exception as exc:  # noqa: BLE001 - any reader failure is a malformed file
        raise DataFormatError(f"{path}: not a direct model file ({type(exc).__name__}: "
                              f"{exc})") from None


def _as_model(model) -> DirectModel:
    if isinstance(model, DirectModel):
        return model
    if model is None:
        return load_direct(default_model_path())
    return load_direct(model)


def _features(edges, dt, zero_force, pos, frc):
    """``(n, 3, 2 m)`` features of one recording: the core's own online step."""
    m = len(edges) - 1
    p = core.DIRECT_PARAMS.new(kind=0, horizon=1, dt=dt, zero_force=float(zero_force),
                               edges=(m + 1,), coef=(2 * m,))
    core.DIRECT_PARAMS.set(p, "edges", edges)
    s = core.DIRECT_STATE.new(xring=(int(edges[-1]) + 1, 3), sring=(int(edges[-1]) + 1, 3),
                              feat=(3, 2 * m))
    out = np.zeros((len(pos), 3, 2 * m))
    core.direct_features_run(p, s, np.ascontiguousarray(pos), np.ascontiguousarray(frc), out)
    return out


def _ridge(Xs, y, lam):
    n = Xs.shape[1]
    return np.linalg.solve(Xs.T @ Xs + lam * len(y) * np.eye(n), Xs.T @ y)


def fit_direct(recordings, dt: float, horizons=(10, 20, 50), edges=None,
               zero_force: bool = True, ridge_grid=RIDGE_GRID, damping_time: float = 0.5,
               meta: dict | None = None) -> DirectModel:
    """Fit a :class:`DirectModel` on ``recordings``: a list of ``(position, force)`` pairs,
    each ``(n, 3)`` [m], [N] sampled every ``dt`` s. ``edges`` [samples] default to
    :data:`DEFAULT_EDGES_S` at this ``dt``. See the module docstring."""
    dt = positive(dt, "dt")
    hs = [check_horizon(h) for h in np.atleast_1d(horizons)]
    if not recordings:
        raise CocarryError("fit_direct: no training recordings")
    if edges is None:
        edges = sorted({int(round(e / dt)) for e in DEFAULT_EDGES_S})
    edges = np.asarray(edges, dtype=int)
    if edges[0] != 0 or np.any(np.diff(edges) <= 0):
        raise CocarryError(f"edges: must start at 0 and increase, got {edges.tolist()}")
    pairs = [check_pair(p, f) for p, f in recordings]
    feats = [_features(edges, dt, zero_force, p, f) for p, f in pairs]
    m2 = 2 * (len(edges) - 1)
    coef = np.zeros((len(hs), m2))
    ridges = np.zeros(len(hs))
    for r, H in enumerate(hs):
        blocks = []          # (X, y, fold) per recording and axis
        for (pos, _), F in zip(pairs, feats, strict=True):
            n = len(pos) - H
            if n < 10:
                continue
            fold = np.minimum((np.arange(n) * 5) // n, 4)
            for a in range(3):
                blocks.append((F[:n, a, :], pos[H:, a] - pos[:n, a], fold))
        if not blocks:
            raise CocarryError(f"fit_direct: the training recordings are too short for "
                               f"horizon {H} (need > {H + 10} samples)")
        X = np.vstack([b[0] for b in blocks])
        y = np.concatenate([b[1] for b in blocks])
        fold = np.concatenate([b[2] for b in blocks])
        scale = np.sqrt(np.mean(X**2, axis=0))
        scale[scale == 0] = 1.0
        Xs = X / scale
        best, best_lam = np.inf, ridge_grid[0]
        for lam in ridge_grid:
            sse = 0.0
            for k in range(5):
                tr, te = fold != k, fold == k
                beta = _ridge(Xs[tr], y[tr], lam)
                sse += float(np.sum((y[te] - Xs[te] @ beta) ** 2))
            if sse < best:
                best, best_lam = sse, lam
        coef[r] = _ridge(Xs, y, best_lam) / scale
        ridges[r] = best_lam
    model = DirectModel(dt, edges, hs, coef, zero_force, ridges, None, damping_time, meta)
    # the mixture's prior: every expert's mean squared error on the training data
    prior = np.zeros((len(hs), core.N_EXP))
    for r, H in enumerate(hs):
        S, N = np.zeros(core.N_EXP), 0.0
        for pos, frc in pairs:
            if len(pos) <= H:
                continue
            mp = MixPredictor(H, dt, model=model, memory=math.inf, prior_time=0.0)
            mp.run(pos, frc)
            S += core.MIX_STATE.get(mp._s, "S")
            N += core.MIX_STATE.get(mp._s, "N")
        prior[r] = S / max(N, 1.0)
    model.prior = prior
    return model


class DirectPredictor(OnlinePredictor):
    """``direct``: x̂(t + H | t) = x(t) + the fitted linear map of the block-averaged velocity
    and force (:mod:`cocarry.core.pred_direct`). ``model``: a :class:`DirectModel`, a path to
    one, or ``None`` for the shipped default (500 Hz, trained on simulated humans)."""

    name = "direct"

    def __init__(self, horizon: int, dt: float = DEFAULT_DT, model=None):
        super().__init__(horizon, dt)
        self.model = _as_model(model)
        r = self.model.row(self.horizon, self.dt)
        e = self.model.edges
        m = len(e) - 1
        self._build("direct", core.DIRECT_PARAMS, core.DIRECT_STATE,
                    zero_force=float(self.model.zero_force), edges=(m + 1,), coef=(2 * m,),
                    xring=(int(e[-1]) + 1, 3), sring=(int(e[-1]) + 1, 3), feat=(3, 2 * m))
        core.DIRECT_PARAMS.set(self._p, "edges", e)
        core.DIRECT_PARAMS.set(self._p, "coef", self.model.coef[r])


class MixPredictor(OnlinePredictor):
    """``mix``: the online mixture of ``hold``, ``cv``, damped ``cv``, ``direct`` and the
    average of ``cv`` and ``direct``
    (:mod:`cocarry.core.pred_direct`; weights updated only when the truth arrives ``H``
    samples later). ``model`` as for :class:`DirectPredictor` (``"none"``: no ``direct``
    expert and a uniform start); ``eta`` the sharpness of the weights; ``memory`` [s] the
    time constant of the forgotten errors (``inf``: none); ``prior_time`` [s] how much data
    the training error (the prior) is worth; ``experts`` which experts take part (a name of
    :data:`EXPERT_SETS` or a list of :data:`EXPERTS`; default ``all``, ``basic`` without a
    model). :attr:`weights` are the current weights (0 for the experts left out).

    The defaults ``eta = 0.5``, ``memory = 10 s``, ``experts = "all"`` are what the nested
    selection of ``benchmarks/eval_real_prediction.py`` (``select_mix``: inner halves in time)
    picks on both real recordings (``--select-all``)."""

    name = "mix"

    def __init__(self, horizon: int, dt: float = DEFAULT_DT, model=None, eta: float = 0.5,
                 memory: float = 10.0, prior_time: float = 2.0,
                 damping_time: float | None = None, experts=None):
        super().__init__(horizon, dt)
        eta = float(eta)
        if not math.isfinite(eta) or eta < 0:
            raise CocarryError(f"eta: must be a finite number >= 0, got {eta!r}")
        memory = float(memory)
        if not memory > 0:
            raise CocarryError(f"memory: must be > 0 s (inf: no forgetting), got {memory!r}")
        prior_time = float(prior_time)
        if not (math.isfinite(prior_time) and prior_time >= 0):
            raise CocarryError(f"prior_time: must be a finite number >= 0 s, got {prior_time!r}")
        if isinstance(model, str) and model.lower() == "none":
            self.model, r = None, None
        else:
            self.model = _as_model(model)
            r = self.model.row(self.horizon, self.dt)
        active = _expert_mask(experts, self.model is not None)
        self.experts = tuple(e for e, a in zip(core.EXPERTS, active, strict=True) if a)
        tau = damping_time if damping_time is not None else (
            self.model.damping_time if self.model is not None else 0.5)
        tau = positive(tau, "damping_time")
        prior = np.zeros(core.N_EXP)
        n0 = 0.0
        if r is not None and np.all(np.isfinite(self.model.prior[r])):
            prior = self.model.prior[r]
            n0 = prior_time / self.dt
        e = self.model.edges if self.model is not None else np.array([0, 1])
        m = len(e) - 1
        lam = math.exp(-self.dt / memory) if math.isfinite(memory) else 1.0
        self._build("mix", core.MIX_PARAMS, core.MIX_STATE,
                    has_direct=float(self.model is not None), eta=eta, lam=lam, n0=n0,
                    phi=math.exp(-self.dt / tau), prior=prior, active=active,
                    zero_force=float(self.model.zero_force if self.model else 1.0),
                    edges=(m + 1,), coef=(2 * m,), xring=(int(e[-1]) + 1, 3),
                    sring=(int(e[-1]) + 1, 3), feat=(3, 2 * m),
                    pring=(self.horizon, core.N_EXP, 3))
        core.MIX_PARAMS.set(self._p, "edges", e)
        if self.model is not None:
            core.MIX_PARAMS.set(self._p, "coef", self.model.coef[r])

    @property
    def weights(self) -> np.ndarray:
        """The experts' current weights, in the order of :data:`EXPERTS`."""
        return core.MIX_STATE.get(self._s, "weights")

    def run(self, position, force) -> tuple[np.ndarray, np.ndarray]:
        """Over a whole recording (from a reset at its first sample): the predictions
        ``(n, 3)`` (row t: x̂(t + H | t)) and the weights after each sample ``(n, len(EXPERTS))``."""
        pos, frc = check_pair(position, force)
        out = np.empty((len(pos), 3))
        w = np.empty((len(pos), core.N_EXP))
        self.reset(pos[0])
        core.mix_run(self._p, self._s, np.ascontiguousarray(pos), np.ascontiguousarray(frc),
                     out, w)
        return out, w


EXPERTS = core.EXPERTS
