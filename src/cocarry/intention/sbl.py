"""Sparse-Bayesian-learning (RVM) intention predictor of K. Li et al. (thesis §3.2, eqs. 3.11–3.16).

Model per axis (eq. 3.13/3.14)::

    x_d(k) = a1 y(k−1) + … + a_n y(k−n) + Σ_{j=1..q} b_jᵀ F(u(k−j)) + ζ(k),   u = [f, ẋ, x]

with the weights ω found by Tipping's sparse Bayesian learning (eq. 3.15): every weight has its
own precision α_i, the noise precision is β, and the evidence maximisation

    Σ = (β ΦᵀΦ + diag α)⁻¹,  μ = β Σ Φᵀ t,  γ_i = 1 − α_i Σ_ii,
    α_i ← γ_i / μ_i²,  β ← (N − Σγ) / ‖t − Φμ‖²

drives the weights of irrelevant regressors to zero (α_i → ∞, pruned). The updates only need
ΦᵀΦ, Φᵀt, tᵀt and N, so the online predictor keeps exponentially-forgotten versions of these
(O(1) per sample) and re-estimates every ``refit`` samples. :func:`ard_oracle` runs
scikit-learn's ``ARDRegression`` (same updates, gamma priors 1e-6) for comparison; the tests show
both give the same weights when sklearn's pruning threshold is lifted (its default
``threshold_lambda = 1e4`` prunes the tiny, *relevant* input coefficients of unscaled 500 Hz
data — we scale every regressor instead, so relevance is not confused with magnitude).

Assumptions where the paper/thesis are unclear (each is tested or stated in docs/intention.md):

1. ``x_d`` (desired position) is not measurable; its realisation is the measured position one
   sample later (the human leads, the robot follows).
2. ``x_I`` in eq. 3.15 is the *target vector* ``t`` of the regression (the observed outputs), not
   ``φ(k+1)`` as the thesis assumed: ``Φᵀ x_I`` must be a vector of regressor-target products.
3. The output is modelled in increments: ``y = d = Δx`` and ``x = x(k−1) + d`` (a known
   integrator, as in our ARX and NARX). Fitting ``a`` on absolute positions needs them exactly
   at the integrator and any error drifts.
4. ``ẋ`` is the backward difference ``d / dt``; ``F`` is the dictionary ``[f, ẋ, x]`` (``linear``)
   or additionally ``[f², ẋ², f·ẋ]`` (``quadratic``), each regressor scaled to unit size.
5. Eq. 3.16 (multi-step over ``H_p``) with ``H_u = 1``: the future force is held at ``f(k)`` and
   the future ``ẋ``, ``x`` inside ``F`` are the model's own predictions. For the linear dictionary
   this *is* ``S_x x̃(k) + S_u U(k)``; for the nonlinear one the recursion is its generalisation.
"""

from __future__ import annotations

import numpy as np

from .. import DEFAULT_DT
from .._validation import positive
from ..errors import CocarryError
from ._base import OnlinePredictor, Ring

__all__ = ["SBLPredictor", "ard_oracle", "sparse_bayes", "sparse_bayes_stats"]

ALPHA_MAX = 1e12  # precision above which a weight is pruned (scaled regressors)


def sparse_bayes_stats(S, b, c, n, n_iter: int = 200, tol: float = 1e-8, alpha=None,
                       beta: float | None = None):
    """Tipping's α/β re-estimation from sufficient statistics ``S = ΦᵀΦ``, ``b = Φᵀt``,
    ``c = tᵀt`` and the (effective) number of samples ``n``.

    Returns ``(mu, alpha, beta, Sigma)``; pruned weights have ``mu = 0`` and ``alpha = ALPHA_MAX``.
    """
    S = np.asarray(S, dtype=float)
    b = np.asarray(b, dtype=float)
    m = b.size
    alpha = np.ones(m) if alpha is None else np.array(alpha, dtype=float)
    if beta is None:
        var = max(c / max(n, 1.0), 1e-30)
        beta = 1.0 / (0.1 * var) if var > 0 else 1.0
    mu = np.zeros(m)
    Sigma = np.zeros((m, m))
    for _ in range(int(n_iter)):
        keep = alpha < ALPHA_MAX
        if not keep.any():
            mu = np.zeros(m)
            break
        Sk = S[np.ix_(keep, keep)]
        Ainv = beta * Sk + np.diag(alpha[keep])
        L = None
        jitter = 0.0
        for _try in range(6):
            try:
                L = np.linalg.cholesky(Ainv + jitter * np.eye(keep.sum()))
                break
            except np.linalg.LinAlgError:
                jitter = max(jitter * 100.0, 1e-12 * max(np.trace(Ainv), 1e-300))
        if L is None or not np.isfinite(L).all():
            break  # numerically singular: keep the previous estimate
        Li = np.linalg.inv(L)
        Sig = Li.T @ Li
        mk = beta * Sig @ b[keep]
        mu = np.zeros(m)
        mu[keep] = mk
        Sigma = np.zeros((m, m))
        Sigma[np.ix_(keep, keep)] = Sig
        gamma = 1.0 - alpha[keep] * np.diag(Sig)
        rss = max(c - 2.0 * mk @ b[keep] + mk @ Sk @ mk, 1e-300)
        new_alpha = alpha.copy()
        new_alpha[keep] = np.minimum(gamma / np.maximum(mk**2, 1e-300), ALPHA_MAX)
        new_beta = max(n - gamma.sum(), 1e-12) / rss
        done = (np.max(np.abs(np.log(new_alpha[keep]) - np.log(alpha[keep]))) < tol
                and abs(np.log(new_beta / beta)) < tol)
        alpha, beta = new_alpha, new_beta
        if done:
            break
    mu[alpha >= ALPHA_MAX] = 0.0
    return mu, alpha, beta, Sigma


def sparse_bayes(Phi, t, n_iter: int = 300, tol: float = 1e-8):
    """Batch sparse Bayesian regression of ``t`` (n,) on ``Phi`` (n, m): ``(mu, alpha, beta)``."""
    Phi = np.asarray(Phi, dtype=float)
    t = np.asarray(t, dtype=float)
    if Phi.ndim != 2 or t.shape != (Phi.shape[0],):
        raise CocarryError(f"sparse_bayes: Phi (n, m) and t (n,) expected, got {Phi.shape}, "
                           f"{t.shape}")
    if not (np.isfinite(Phi).all() and np.isfinite(t).all()):
        raise CocarryError("sparse_bayes: Phi and t must be finite")
    mu, alpha, beta, _ = sparse_bayes_stats(Phi.T @ Phi, Phi.T @ t, float(t @ t),
                                            float(len(t)), n_iter=n_iter, tol=tol)
    return mu, alpha, beta


def ard_oracle(Phi, t, threshold_lambda: float = 1e10, max_iter: int = 300):
    """scikit-learn's ``ARDRegression`` (no intercept) on the same problem: its coefficients."""
    from sklearn.linear_model import ARDRegression

    model = ARDRegression(fit_intercept=False, threshold_lambda=threshold_lambda,
                          max_iter=max_iter, tol=1e-10)
    model.fit(np.asarray(Phi, dtype=float), np.asarray(t, dtype=float))
    return model.coef_, model.lambda_, model.alpha_


def _features(fs, vs, xs, kind: str) -> np.ndarray:
    """Dictionary F(u) for scaled force, velocity, position arrays of shape (3,)."""
    if kind == "linear":
        return np.stack([fs, vs, xs], axis=1)
    return np.stack([fs, vs, xs, fs * fs, vs * vs, fs * vs], axis=1)


class SBLPredictor(OnlinePredictor):
    """Online SBL predictor (see module docstring), per axis, O(1) per sample.

    Settings: ``n`` output lags (``a`` weights), ``q`` input lags, ``features`` ``'linear'`` or
    ``'quadratic'``, ``lam`` forgetting factor of the statistics, ``refit`` samples between
    re-estimations (``iters`` Tipping iterations each, warm-started), scales ``f_scale`` [N],
    ``v_scale`` [m/s], ``x_scale`` [m]. ``weights`` (3, m) fixes the weights (no learning).
    """

    name = "sbl"

    def __init__(self, horizon, dt=DEFAULT_DT, n: int = 2, q: int = 2, features: str = "linear",
                 lam: float = 0.998, refit: int = 10, iters: int = 5, f_scale: float = 10.0,
                 v_scale: float = 0.2, x_scale: float = 1.0, max_speed: float = 3.0,
                 weights=None):
        super().__init__(horizon, dt)
        for name, val in (("n", n), ("q", q), ("refit", refit), ("iters", iters)):
            if isinstance(val, bool) or int(val) != val or val < (0 if name == "n" else 1):
                raise CocarryError(f"{name}: must be a positive integer, got {val!r}")
        if features not in ("linear", "quadratic"):
            raise CocarryError(f"features: expected 'linear' or 'quadratic', got {features!r}")
        if not 0.5 < lam <= 1.0:
            raise CocarryError(f"lam: forgetting factor must be in (0.5, 1], got {lam!r}")
        self.n, self.q, self.features = int(n), int(q), features
        self.lam, self.refit, self.iters = float(lam), int(refit), int(iters)
        self.f_scale = positive(f_scale, "f_scale")
        self.v_scale = positive(v_scale, "v_scale")
        self.x_scale = positive(x_scale, "x_scale")
        self.max_speed = positive(max_speed, "max_speed")
        self.n_feat = 3 if features == "linear" else 6
        self.m = self.n + self.q * self.n_feat
        self.fixed = None
        if weights is not None:
            w = np.asarray(weights, dtype=float)
            if w.shape != (3, self.m) or not np.isfinite(w).all():
                raise CocarryError(f"weights: expected finite (3, {self.m}), got {w.shape}")
            self.fixed = w

    @property
    def d_scale(self) -> float:
        return self.v_scale * self.dt

    def _reset(self, x0):
        m = self.m
        self._S = np.zeros((3, m, m))
        self._b = np.zeros((3, m))
        self._c = np.zeros(3)
        self._N = 0.0
        self.weights = np.zeros((3, m)) if self.fixed is None else self.fixed.copy()
        self.alpha = np.ones((3, m))
        self.beta = [None, None, None]
        self._x = x0.copy()
        self._d = Ring(max(self.n, 1) + 1, np.zeros(3))
        self._F = [np.zeros((3, self.n_feat)) for _ in range(self.q + 1)]
        self._k = 0

    def _phi(self, d_hist, F_hist) -> np.ndarray:
        parts = [np.stack(d_hist[: self.n], axis=1)] if self.n else []
        parts += [F_hist[j] for j in range(self.q)]
        return np.concatenate(parts, axis=1)

    def _step(self, x, f):
        d_new = (x - self._x) / self.d_scale
        self._x = x.copy()
        d_hist = [self._d.last(i) for i in range(self.n)]
        phi = self._phi(d_hist, self._F)                 # regressor of d(t)
        if self.fixed is None:
            lam = self.lam
            self._S = lam * self._S + phi[:, :, None] * phi[:, None, :]
            self._b = lam * self._b + phi * d_new[:, None]
            self._c = lam * self._c + d_new**2
            self._N = lam * self._N + 1.0
            self._k += 1
            if self._k % self.refit == 0 and self._N > 2 * self.m:
                for a in range(3):
                    mu, al, be, _ = sparse_bayes_stats(self._S[a], self._b[a], self._c[a],
                                                       self._N, n_iter=self.iters,
                                                       alpha=self.alpha[a], beta=self.beta[a])
                    if np.isfinite(mu).all():
                        self.weights[a], self.alpha[a], self.beta[a] = mu, al, be
        self._d.push(d_new)
        F_now = _features(f / self.f_scale, d_new * self.d_scale / self.dt / self.v_scale,
                          x / self.x_scale, self.features)
        self._F.insert(0, F_now)
        self._F.pop()
        return self._rollout(x, f)

    def _rollout(self, x, f):
        """Eq. 3.16 with H_u = 1: iterate the model ``horizon`` steps, force held."""
        w = self.weights
        dmax = self.max_speed * self.dt / self.d_scale
        d_hist = [self._d.last(i) for i in range(self.n)]
        F_hist = list(self._F)
        xs = x.copy()
        fs = f / self.f_scale
        for _ in range(self.horizon):
            phi = self._phi(d_hist, F_hist)
            d = np.clip(np.einsum("ai,ai->a", w, phi), -dmax, dmax)
            xs = xs + d * self.d_scale
            if self.n:
                d_hist.insert(0, d)
                d_hist.pop()
            F_hist.insert(0, _features(fs, d * self.d_scale / self.dt / self.v_scale,
                                       xs / self.x_scale, self.features))
            F_hist.pop()
        return xs
