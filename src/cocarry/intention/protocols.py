"""The two evaluation protocols, kept apart (see docs/intention.md).

**Thesis protocol** (thesis Algorithm 1, Tables 3.2–3.4): the first ``min_p`` samples are given
(measured positions and forces); then every ``L`` samples the model is refitted on *all data so
far* — where the positions after the start are the model's own earlier predictions — and the
positions of the next ``L`` samples are forecast from their forces. No measured position is used
after the start. The last block may be shorter than ``L`` (we forecast it too, so every sample
after the start is predicted; the thesis' "end error" is the error at the last sample).

**Online H-step-ahead protocol** (what the controller needs): at every sample t, using only
measurements up to t, predict x(t + H); the error is ``e(t+H) = x(t+H) − x̂(t+H | t)``.

Errors are always ``truth − prediction`` (metres), per axis.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import CocarryError
from ._base import check_horizon, check_pair

__all__ = ["error_stats", "online_protocol", "thesis_protocol", "thesis_protocol_literal",
           "THESIS_LENGTHS"]

THESIS_LENGTHS = (20, 50, 75, 100, 150)
"""Prediction lengths ``L`` (``min_f``) of thesis Tables 3.2–3.4 [samples]."""

BLOWUP_FACTOR = 1e3
"""A thesis-protocol axis whose |error| exceeds ``BLOWUP_FACTOR · (ptp(position) + 1 m)`` has
diverged (see :func:`thesis_protocol`)."""


def error_stats(error: np.ndarray) -> dict:
    """Per-axis statistics of a signed error ``(n, 3)`` [m]: ``max_abs_error`` (the signed value
    of largest magnitude, as in thesis Table 3.2), ``end_error`` (last sample), ``mean_error``
    (signed mean) and ``rmse``."""
    err = np.asarray(error, dtype=float)
    if err.ndim != 2 or err.shape[0] < 1:
        raise CocarryError(f"error: expected a non-empty (n, n_axes) array, got {err.shape}")
    out = {}
    for i, ax in enumerate("xyz"[: err.shape[1]]):
        e = err[:, i]
        k = int(np.argmax(np.abs(e)))
        # scaled by the largest error so that huge (diverging) errors do not overflow e**2
        s = abs(float(e[k]))
        rmse = s * float(np.sqrt(np.mean((e / s) ** 2))) if 0 < s < np.inf else s
        out[ax] = {
            "max_abs_error": float(e[k]),
            "end_error": float(e[-1]),
            "mean_error": float(np.mean(e)),
            "rmse": rmse,
        }
    return out


def thesis_protocol(model, position, force, length: int, min_p: int | None = None) -> dict:
    """Run thesis Algorithm 1 with a batch ``model`` (an object with ``fit(y, u)`` and
    ``forecast(fitted, y, u, u_future)``; see :func:`cocarry.intention.batch_model`).

    ``length`` is ``L`` (``min_f``), ``min_p`` the number of start samples (default ``L``).
    Returns ``prediction`` ``(n, 3)`` (the first ``min_p`` rows are the given start),
    ``error`` ``(n − min_p, 3)``, ``stats`` (:func:`error_stats`), ``us_per_sample``, ``start``,
    ``diverged`` (any axis) and ``diverged_axes``.

    An axis *diverged* when its forecast overflowed (non-finite) or blew up while staying finite:
    some ``|error| > BLOWUP_FACTOR · (ptp(position) + 1 m)`` on that axis (an unstable refitted
    model can reach 1e24 m without overflowing). A diverged axis gets ``inf`` statistics, so no
    blow-up is ever printed as an ordinary number. The check is evaluation only (it uses the
    truth, like the errors); the prediction itself never sees a measured position after the start.
    """
    pos, frc = check_pair(position, force)
    L = check_horizon(length)
    min_p = L if min_p is None else check_horizon(min_p, "min_p")
    n = pos.shape[0]
    if min_p >= n:
        raise CocarryError(f"min_p: {min_p} start samples leave nothing to predict in {n}")
    y = np.empty_like(pos)
    y[:min_p] = pos[:min_p]
    k = min_p
    t0 = time.perf_counter()
    while k < n:
        e = min(k + L, n)
        fitted = model.fit(y[:k], frc[:k])
        y[k:e] = model.forecast(fitted, y[:k], frc[:k], frc[k:e])
        if not np.isfinite(y[k:e]).all():
            # a diverged forecast: keep the (huge) finite values out of the statistics by
            # marking them; the model stays diverged from here on, as it would in MATLAB.
            y[k:] = np.nan
            break
        k = e
    elapsed = time.perf_counter() - t0
    return {**_evaluate(pos, y, min_p, elapsed, n - min_p), "min_p": min_p}


def _evaluate(pos, y, start, elapsed, n_pred) -> dict:
    """Errors, per-axis divergence flags and statistics of a thesis-protocol run."""
    err = pos[start: len(y)] - y[start:]
    bound = BLOWUP_FACTOR * (np.ptp(pos, axis=0) + 1.0)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(err).all(axis=0) | ~(np.abs(err) <= bound).all(axis=0)
    stats = error_stats(np.where(bad, np.inf, err) if bad.any() else err)
    return {"prediction": y, "error": err, "stats": stats, "start": start,
            "diverged": bool(bad.any()),
            "diverged_axes": ["xyz"[i] for i in np.flatnonzero(bad)],
            "us_per_sample": 1e6 * elapsed / max(n_pred, 1)}


def thesis_protocol_literal(model, position, force, length: int, min_p: int | None = None,
                            reuse_start_forces: bool = True,
                            drop_force_at_forecast: bool = True) -> dict:
    """Thesis Algorithm 1 transcribed line by line as the streaming loop it is printed as.

    One force sample arrives per loop iteration. While ``len(p_list) <= min_p`` the measured
    position and the force are appended to ``p_list``/``f_list`` (so ``min_p + 1`` start
    samples). Every iteration that does not forecast appends its force to ``f_list,future`` —
    *also during the start*, so the first forecast is driven by the start forces again
    (``reuse_start_forces``); and the iteration that forecasts does not keep its own force
    (``drop_force_at_forecast``: one force in every ``L + 1`` is lost). The predictions and the
    future forces are appended to the lists and the model is refitted on the lists. This
    reproduces the thesis' Tables 3.2–3.4 (see docs/intention.md); :func:`thesis_protocol` is
    the algorithm as intended (no lost or repeated forces). The two flags switch the two
    bookkeeping effects off, for the attribution in the experiment.

    The output list is compared with the truth index by index, as the lists are what the
    thesis plotted: ``prediction`` is ``p_list`` cut to ``min(len(p_list), n)`` rows,
    ``error = position[start:m] − prediction[start:]`` with ``start = min_p + 1``; the other
    keys as :func:`thesis_protocol`. Forecasts happen every ``L + 1`` incoming samples; since
    the first block re-uses the start forces ``p_list`` can run ahead of the data (it is cut at
    ``n``), and the last, incomplete block of future forces is never forecast.
    """
    pos, frc = check_pair(position, force)
    L = check_horizon(length)
    min_p = L if min_p is None else check_horizon(min_p, "min_p")
    n = pos.shape[0]
    if min_p + 1 >= n:
        raise CocarryError(f"min_p: {min_p} start samples leave nothing to predict in {n}")
    p_list, f_list, f_future = [], [], []
    t0 = time.perf_counter()
    broke = False
    for i in range(n):
        f = frc[i]
        starting = len(p_list) <= min_p
        if starting:
            p_list.append(pos[i])
            f_list.append(f)
        if len(f_future) == L:
            y = np.asarray(p_list)
            u = np.asarray(f_list)
            u_fut = np.asarray(f_future)
            fitted = model.fit(y, u)
            pred = model.forecast(fitted, y, u, u_fut)
            p_list.extend(pred)
            f_list.extend(u_fut)
            f_future = [] if drop_force_at_forecast else [f]
            if not np.isfinite(pred).all():
                broke = True  # diverged: as in thesis_protocol, every axis is marked
                break
        elif reuse_start_forces or not starting:
            f_future.append(f)
    elapsed = time.perf_counter() - t0
    if broke:
        p_list.extend(np.full(3, np.nan) for _ in range(n - len(p_list)))
    m = min(len(p_list), n)
    y = np.asarray(p_list[:m], dtype=float)
    if m <= min_p + 1:
        raise CocarryError(f"length: L = {L} leaves no complete prediction block in {n} samples")
    return {**_evaluate(pos, y, min_p + 1, elapsed, m - min_p - 1), "min_p": min_p}


def online_protocol(predictor, position, force) -> dict:
    """Run an online predictor over a recording: ``prediction[t] = x̂(t + H | t)``.

    Returns ``prediction`` ``(n, 3)``, the aligned ``target`` ``x(t+H)`` and ``error``
    ``x(t+H) − x̂(t+H | t)`` for ``t = 0 … n − H − 1``, ``stats`` and ``us_per_sample`` (wall
    time of ``step`` including input checks).
    """
    pos, frc = check_pair(position, force)
    H = predictor.horizon
    n = pos.shape[0]
    if n <= H:
        raise CocarryError(f"horizon {H} is not shorter than the recording ({n} samples)")
    predictor.reset(pos[0])
    pred = np.empty_like(pos)
    step = predictor.step
    t0 = time.perf_counter()
    for k in range(n):
        pred[k] = step(pos[k], frc[k])
    elapsed = time.perf_counter() - t0
    err = pos[H:] - pred[:-H]
    return {"prediction": pred, "target": pos[H:], "error": err, "stats": error_stats(err),
            "us_per_sample": 1e6 * elapsed / n}
