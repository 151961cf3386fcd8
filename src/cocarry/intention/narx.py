"""NARX network (thesis §3.2, eq. 3.17, Table 3.5): ``narxnet(1:2, 1:2, 10)`` trained with
Levenberg–Marquardt (analytic Jacobian), open loop (series-parallel); predicts closed loop.

Network, per axis (one network shared by x, y, z, as the thesis trained one per axis on all three
axes of its data set)::

    z(t) = [u(t−1), u(t−2), d(t−1), d(t−2)] / scales          (input delays 1:2, feedback 1:2)
    Δd̂(t) = a_scale · W2 · (tanh(W1 z + b1) − tanh(b1))      (10 tanh hidden units, linear out)
    d̂(t) = d(t−1) + Δd̂(t),   ŷ(t) = y(t−1) + d̂(t)

Deviations from MATLAB's ``narxnet`` and why (each closes one failure the thesis reported):

* **Feedback signal is the position increment** ``d(t) = y(t) − y(t−1)`` and the position is its
  running sum. The network sees no absolute position, so it cannot "struggle with the start
  value" (thesis §3.2 discussion) and works anywhere in the workspace.
* **The network outputs the change of the increment** (a discrete acceleration) and the two
  integrations are fixed (a linear skip connection). Newton's law is a double integrator; a
  network that has to reproduce the integrator itself needs a loop gain of exactly 1, and a
  1e-4 error there grows as e^(1e-4·n) in closed loop (we measured metre-sized drift on mjt1–4).
* **Zero at rest by construction**: the output is ``W2 (h(z) − h(0))`` with no output bias, so
  zero force and zero velocity give exactly zero motion — a closed loop that integrates twice
  cannot tolerate even a 1e-9 m/sample offset at rest.
* **Symmetric scaling** ``z / max|z|`` (MATLAB's ``mapminmax`` maps to [−1, 1] too, but with an
  offset, which would break the zero-at-rest property).
* Training data add what the thesis said was missing: **force-noise augmentation** (the measured
  UR10e sensor noise), **rest segments** (no motion, noisy force) and normalisation.

Training: :func:`train_narx` — per-trajectory regressor blocks (never concatenated across
trajectories), held-out blocks for validation with MATLAB's early stop (6 validation failures),
trainlm's μ schedule (1e-3, ×0.1 on success, ×10 on failure, stop above 1e10). Training is
offline and stays numpy; the forward pass (evaluation, closed-loop simulation, the online
predictor, the thesis protocol's forecast) is the compiled core's
(:mod:`cocarry.core.pred_narx`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import DEFAULT_DT
from .._validation import positive
from ..core import pred_narx as core
from ..errors import CocarryError, DataFormatError
from ._base import OnlinePredictor, check_pair

__all__ = ["DEFAULT_MODEL_PATH", "NarxNet", "NarxPredictor", "load_narx", "train_narx"]

DEFAULT_MODEL_PATH = Path(__file__).with_name("data") / "narx_default.npz"
"""The small model shipped with the package (``cocarry train-narx`` regenerates it)."""

N_IN = 4  # u(t-1), u(t-2), d(t-1), d(t-2)


@dataclass
class NarxNet:
    """Weights and scales of the per-axis NARX network (see module docstring).

    ``W1`` (hidden, 4), ``b1`` (hidden,), ``W2`` (hidden,); ``u_scale`` [N], ``d_scale``
    [m/sample] (input increments), ``a_scale`` [m/sample²] (output); ``dt`` [s] the sample time
    it was trained at; ``meta`` training record.
    """

    W1: np.ndarray
    b1: np.ndarray
    W2: np.ndarray
    u_scale: float
    d_scale: float
    a_scale: float
    dt: float = DEFAULT_DT
    meta: dict = field(default_factory=dict)

    @property
    def hidden(self) -> int:
        return self.W2.shape[0]

    @property
    def n_params(self) -> int:
        return self.W1.size + self.b1.size + self.W2.size

    # ---------------------------------------------------------------- parameters as a vector
    def get_params(self) -> np.ndarray:
        return np.concatenate([self.W1.ravel(), self.b1, self.W2])

    def set_params(self, p: np.ndarray) -> None:
        h = self.hidden
        self.W1 = p[: h * N_IN].reshape(h, N_IN).copy()
        self.b1 = p[h * N_IN: h * N_IN + h].copy()
        self.W2 = p[h * N_IN + h:].copy()

    # ---------------------------------------------------------------- evaluation
    def _weights(self):
        """``(W1, b1, h0, W2)`` as the core takes them (contiguous float64, ``h0 = tanh(b1)``)."""
        W1 = np.ascontiguousarray(self.W1, dtype=float)
        b1 = np.ascontiguousarray(self.b1, dtype=float)
        W2 = np.ascontiguousarray(self.W2, dtype=float)
        h0 = np.empty_like(b1)
        core.narx_h0(b1, h0)
        return W1, b1, h0, W2

    def forward_scaled(self, Z: np.ndarray) -> np.ndarray:
        """Network output (scaled increment) for scaled regressors ``Z`` (n, 4)
        (:func:`cocarry.core.pred_narx.narx_out` per row)."""
        Z = np.ascontiguousarray(Z, dtype=float)
        out = np.empty(Z.shape[0])
        core.narx_forward_rows(*self._weights(), Z, out)
        return out

    def jacobian(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Output and its analytic Jacobian w.r.t. the parameter vector, ``(n,)``, ``(n, P)``
        (training)."""
        H = np.tanh(Z @ self.W1.T + self.b1)
        h0 = np.tanh(self.b1)
        G = (1.0 - H**2) * self.W2                    # d out / d (pre-activation), (n, h)
        dW1 = G[:, :, None] * Z[:, None, :]           # (n, h, 4)
        db1 = G - (1.0 - h0**2) * self.W2              # minus the h(0) term
        dW2 = H - h0
        J = np.concatenate([dW1.reshape(Z.shape[0], -1), db1, dW2], axis=1)
        return self.forward_scaled(Z), J

    def simulate(self, force, y0, d0=(0.0, 0.0), u0=(0.0, 0.0)) -> np.ndarray:
        """Closed-loop (parallel) simulation: positions ``(n, k)`` from forces ``(n, k)`` [N]
        (:func:`cocarry.core.pred_narx.narx_simulate`).

        ``y0`` (k,) is the position at sample 0; ``d0`` the increments d(0), d(−1) and ``u0``
        the forces before sample 0 — zeros mean the motion starts at rest. Row t of the result
        uses forces up to t − 1 only (input delays 1:2).
        """
        f = np.asarray(force, dtype=float)
        if f.ndim == 1:
            f = f[:, None]
        k = f.shape[1]
        return self._simulate(f, np.broadcast_to(np.asarray(y0, dtype=float), (k,)),
                              d0[0], d0[1], np.full(k, float(u0[0])))

    def _simulate(self, f, y0, d1, d2, u_before) -> np.ndarray:
        """:meth:`simulate` with ``d1``, ``d2`` [m/sample] and ``u_before`` [N] per axis."""
        n, k = f.shape
        out = np.empty((n, k))
        ones = np.ones(k)
        core.narx_simulate(*self._weights(), self.a_scale / self.d_scale, self.d_scale,
                           np.ascontiguousarray(f / self.u_scale),
                           np.ascontiguousarray(u_before / self.u_scale * ones),
                           np.asarray(d1, dtype=float) / self.d_scale * ones,
                           np.asarray(d2, dtype=float) / self.d_scale * ones,
                           np.array(y0, dtype=float), out)
        return out

    # ---------------------------------------------------------------- persistence
    def save(self, path: str | Path) -> Path:
        """Write the model as a small ``.npz`` (float64 weights + JSON metadata)."""
        p = Path(path)
        if p.suffix != ".npz":
            raise CocarryError(f"model file must end in .npz, got {p.name!r}")
        from ..outputs import save_npz

        return save_npz(p, W1=self.W1, b1=self.b1, W2=self.W2,
                        scales=np.array([self.u_scale, self.d_scale, self.a_scale, self.dt]),
                        meta=np.array(json.dumps(self.meta)), kind=np.array("cocarry-narx-1"))


def load_narx(path: str | Path | None = None) -> NarxNet:
    """Load a model written by :meth:`NarxNet.save` (default: the shipped model)."""
    p = Path(path) if path is not None else DEFAULT_MODEL_PATH
    if not p.exists():
        raise FileNotFoundError(f"no such NARX model file: {p}")
    try:
        with np.load(p, allow_pickle=False) as z:
            if str(z["kind"]) != "cocarry-narx-1":
                raise DataFormatError(f"{p}: not a cocarry NARX model")
            W1, b1, W2 = z["W1"], z["b1"], z["W2"]
            u_scale, d_scale, a_scale, dt = (float(v) for v in z["scales"])
            meta = json.loads(str(z["meta"]))
    except (KeyError, ValueError, OSError) as exc:
        raise DataFormatError(f"{p}: not a readable NARX model ({exc})") from None
    _check_weights(W1, b1, W2, str(p), DataFormatError)
    return NarxNet(W1=W1, b1=b1, W2=W2, u_scale=u_scale, d_scale=d_scale, a_scale=a_scale,
                   dt=dt, meta=meta)


def _check_weights(W1, b1, W2, what: str, error=CocarryError) -> None:
    """Raise ``error`` naming ``what`` unless the weights have consistent shapes ``(h, 4)``,
    ``(h,)``, ``(h,)`` and are finite (the compiled forward pass indexes them unchecked)."""
    if W1.ndim != 2 or W1.shape[1] != N_IN or b1.shape != (W1.shape[0],) or W2.shape != b1.shape:
        raise error(f"{what}: inconsistent weight shapes W1 {W1.shape}, b1 {b1.shape}, W2 "
                    f"{W2.shape} (expected (h, {N_IN}), (h,), (h,))")
    for name, arr in (("W1", W1), ("b1", b1), ("W2", W2)):
        if not np.isfinite(arr).all():
            raise error(f"{what}: non-finite weights in {name}")


# ====================================================================== training
def regressor_block(position, force) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop regressors ``[u(t−1), u(t−2), d(t−1), d(t−2)]`` and targets
    ``d(t) − d(t−1)`` of one single-axis block (1-D ``position`` [m], ``force`` [N]);
    rows t = 3 … n−1."""
    y = np.asarray(position, dtype=float)
    u = np.asarray(force, dtype=float)
    d = np.diff(y)  # d[k] = y[k+1] - y[k]  -> increment at sample k+1
    n = len(y)
    if n < 5:
        raise CocarryError(f"a NARX training block needs at least 5 samples, got {n}")
    t = np.arange(3, n)
    Z = np.column_stack([u[t - 1], u[t - 2], d[t - 2], d[t - 3]])
    return Z, d[t - 1] - d[t - 2]


def _lm(net: NarxNet, Ztr, ytr, Zva, yva, epochs: int, progress: bool, max_fail: int = 6,
        mu: float = 1e-3, mu_dec: float = 0.1, mu_inc: float = 10.0, mu_max: float = 1e10,
        min_grad: float = 1e-12):
    """MATLAB ``trainlm``: solve (JᵀJ + μI) δ = Jᵀe each epoch; μ ×0.1 on success, ×10 on
    failure; stop at μ > mu_max, gradient < min_grad, or ``max_fail`` validation increases."""
    from tqdm import tqdm

    p = net.get_params()
    out, J = net.jacobian(Ztr)
    e = ytr - out
    sse = float(e @ e)
    best_val = float(np.sum((yva - net.forward_scaled(Zva)) ** 2)) if len(yva) else np.inf
    best_p = p.copy()
    fails = 0
    history = []
    stop = "epochs"
    bar = tqdm(range(epochs), desc="train-narx (LM)", unit="epoch", disable=not progress)
    eye = np.eye(p.size)
    for _epoch in bar:
        JtJ = J.T @ J
        g = J.T @ e
        if np.max(np.abs(g)) < min_grad:
            stop = "min_grad"
            break
        improved = False
        while mu <= mu_max:
            try:
                delta = np.linalg.solve(JtJ + mu * eye, g)
            except np.linalg.LinAlgError:
                mu *= mu_inc
                continue
            net.set_params(p + delta)
            e_new = ytr - net.forward_scaled(Ztr)
            sse_new = float(e_new @ e_new)
            if sse_new < sse:
                p = p + delta
                sse = sse_new
                mu *= mu_dec
                improved = True
                break
            mu *= mu_inc
        if not improved:
            net.set_params(p)
            stop = "mu_max"
            break
        out, J = net.jacobian(Ztr)
        e = ytr - out
        val = float(np.sum((yva - net.forward_scaled(Zva)) ** 2)) if len(yva) else sse
        history.append((sse / len(ytr), val / max(len(yva), 1)))
        if val < best_val:
            best_val, best_p, fails = val, p.copy(), 0
        else:
            fails += 1
            if fails >= max_fail:
                stop = "validation"
                break
        bar.set_postfix(mse=f"{sse / len(ytr):.3g}", mu=f"{mu:.0e}")
    net.set_params(best_p)
    return {"stop": stop, "epochs_run": len(history), "history": history,
            "train_mse": history[-1][0] if history else sse / len(ytr),
            "val_mse": best_val / max(len(yva), 1)}


def training_blocks(n_traj: int = 120, seed: int = 0, window: int = 400, rest_fraction: float = 0.2,
                    noise: bool = True, mass: float = 5.0, dataset=None):
    """Single-axis training blocks from the thesis data set (random minimum-jerk, 5 kg):
    ``n_traj`` trajectories × 3 axes, one random ``window``-sample excerpt each, plus
    ``rest_fraction`` as many rest blocks (constant position). With ``noise`` the forces get the
    measured UR10e sensor noise (:class:`~cocarry.trajectories.SensorNoise`, seeded).

    Returns a list of ``(position, force)`` 1-D pairs.
    """
    from ..trajectories import SensorNoise

    if dataset is None:
        from ..trajectories.dataset import generate_dataset

        dataset = generate_dataset(n_traj, seed=seed, mass=mass)
    rng = np.random.default_rng(seed + 1)
    noise_gen = SensorNoise(std=(0.35,), bias=(0.0,), ar=0.2, seed=seed + 2) if noise else None
    dt = 1.0 / dataset.rate
    blocks = []
    for k in range(min(n_traj, len(dataset))):
        tr = dataset.trajectory(k)
        n = tr.n_samples
        for ax in range(tr.position.shape[1]):
            a = int(rng.integers(0, max(1, n - window)))
            pos = tr.position[a: a + window, ax].copy()
            frc = tr.force[a: a + window, ax].copy()
            if noise_gen is not None and (len(blocks) % 2 == 1):
                # Noise augmentation that keeps the data physical: the noise is a force that
                # acts on the mass, so the position integrates it (Δ²x = dt² n / m). Noise
                # added to the force alone would teach the network to ignore the force and
                # extrapolate its own feedback (the series-parallel pitfall).
                nf = noise_gen.sample(len(frc))[:, 0]
                acc = np.concatenate([[0.0], nf[:-1]]) * dt**2 / mass
                pos += np.cumsum(np.cumsum(acc))
                frc += nf
            blocks.append((pos, frc))
    for _ in range(int(round(rest_fraction * len(blocks)))):
        blocks.append((np.full(window // 2, rng.uniform(-0.5, 0.5)), np.zeros(window // 2)))
    return blocks


def train_narx(blocks, hidden: int = 10, epochs: int = 200, seed: int = 0,
               val_fraction: float = 0.15, progress: bool = True, dt: float = DEFAULT_DT,
               meta: dict | None = None) -> NarxNet:
    """Train a NARX network open loop on single-axis ``(position, force)`` blocks.

    Blocks are split (seeded) into training and validation *blocks*; regressors are built per
    block. Returns the trained :class:`NarxNet` (``meta`` records the training run).
    """
    if len(blocks) < 2:
        raise CocarryError("train_narx: need at least 2 blocks (training + validation)")
    if int(hidden) != hidden or hidden < 1:
        raise CocarryError(f"hidden: must be a positive integer, got {hidden!r}")
    rng = np.random.default_rng(seed)
    Zs, ys = [], []
    for pos, frc in blocks:
        pos, frc = check_pair(np.asarray(pos)[:, None], np.asarray(frc)[:, None], n_axes=1)
        Z, y = regressor_block(pos[:, 0], frc[:, 0])
        Zs.append(Z)
        ys.append(y)
    u_scale = max(float(max(np.abs(Z[:, :2]).max() for Z in Zs)), 1e-12)
    d_scale = max(float(max(np.abs(Z[:, 2]).max() for Z in Zs)), 1e-12)
    a_scale = max(float(max(np.abs(y).max() for y in ys)), 1e-15)
    scale = np.array([u_scale, u_scale, d_scale, d_scale])
    order = rng.permutation(len(blocks))
    n_val = max(1, int(round(val_fraction * len(blocks))))
    val_idx, tr_idx = order[:n_val], order[n_val:]
    Ztr = np.vstack([Zs[i] for i in tr_idx]) / scale
    ytr = np.concatenate([ys[i] for i in tr_idx]) / a_scale
    Zva = np.vstack([Zs[i] for i in val_idx]) / scale
    yva = np.concatenate([ys[i] for i in val_idx]) / a_scale
    # Initialisation: small weights (near-linear tanh regime), seeded.
    W1 = rng.normal(0.0, 0.5, (hidden, N_IN))
    b1 = rng.normal(0.0, 0.5, hidden)
    W2 = rng.normal(0.0, 0.5, hidden)
    net = NarxNet(W1=W1, b1=b1, W2=W2, u_scale=u_scale, d_scale=d_scale, a_scale=a_scale,
                  dt=positive(dt, "dt"))
    rec = _lm(net, Ztr, ytr, Zva, yva, epochs=int(epochs), progress=progress)
    net.meta = {**(meta or {}), "hidden": int(hidden), "seed": int(seed),
                "n_blocks": len(blocks), "n_train_rows": int(len(ytr)),
                "n_val_rows": int(len(yva)), "stop": rec["stop"],
                "epochs_run": rec["epochs_run"], "train_mse_scaled": rec["train_mse"],
                "val_mse_scaled": rec["val_mse"], "trainer": "Levenberg-Marquardt (trainlm)"}
    return net


# ====================================================================== online / batch use
class NarxPredictor(OnlinePredictor):
    """Online H-step prediction with a NARX network: the last two measured increments and forces
    start a closed-loop rollout of ``H`` steps with the force held at ``f(t)`` (compiled:
    :mod:`cocarry.core.pred_narx`).

    ``model`` is a :class:`NarxNet` or a path (default: the shipped model). ``force_gain``
    multiplies the measured force before it enters the network (e.g. to use a network trained
    at 5 kg on a 1 kg force: 5.0).
    """

    name = "narx"

    def __init__(self, horizon, dt=DEFAULT_DT, model=None, force_gain: float = 1.0):
        super().__init__(horizon, dt)
        self.net = _checked(model if isinstance(model, NarxNet) else load_narx(model))
        self.force_gain = positive(force_gain, "force_gain")
        W1, b1, h0, W2 = self.net._weights()
        h = b1.shape[0]
        self._build("narx", core.NARX_PARAMS, core.NARX_STATE, u_scale=self.net.u_scale,
                    d_scale=self.net.d_scale, a_scale=self.net.a_scale,
                    force_gain=self.force_gain, W1=(h, 4), b1=(h,), W2=(h,), h0=(h,))
        for key, val in (("W1", W1), ("b1", b1), ("W2", W2), ("h0", h0)):
            core.NARX_PARAMS.set(self._p, key, val)


def _checked(net: NarxNet) -> NarxNet:
    """``net`` if its weights are consistent and finite (:func:`_check_weights`) and its
    scales positive."""
    _check_weights(*(np.asarray(v, dtype=float) for v in (net.W1, net.b1, net.W2)),
                   "narx model")
    for name in ("u_scale", "d_scale", "a_scale"):
        positive(getattr(net, name), f"narx model: {name}")
    return net


class NarxBatch:
    """Thesis-protocol use of a trained network: no refit, a closed-loop forecast from the
    newest two samples of the (predicted) history."""

    def __init__(self, model=None, force_gain: float = 1.0):
        self.net = _checked(model if isinstance(model, NarxNet) else load_narx(model))
        self.force_gain = positive(force_gain, "force_gain")

    def fit(self, y, u):
        return self.net

    def forecast(self, net, y, u, u_future):
        """Positions of the ``len(u_future)`` samples after ``y``: the closed loop from the
        last sample of ``y`` and its last two increments; the first forecast sample's force
        taps are the last two forces of ``u``, then ``u_future``."""
        g = self.force_gain
        f_all = np.vstack([u[-2:], u_future]) * g  # rows: t-2, t-1, t, t+1, ...
        d1, d2 = (y[-1] - y[-2], y[-2] - y[-3]) if len(y) >= 3 else (0.0, 0.0)
        sim = net._simulate(f_all[1:], y[-1], d1, d2, f_all[0])
        return sim[1:]
