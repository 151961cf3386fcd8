"""Recorded paths (RecordedPath, load_recorded_path): the resampling against closed forms and
scipy, a jittered 50 Hz recording of a known minimum-jerk path, trim/scale, stale rows and the
one-line errors of bad recordings."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from cocarry.errors import CocarryError
from cocarry.trajectories import MinimumJerkTrajectory, Trajectory, write_thesis_recording
from cocarry.trajectories.recorded import (
    DEFAULT_SMOOTHING,
    RecordedPath,
    load_recorded_path,
    stale_leading_rows,
)

RATE = 50.0


def known_path() -> MinimumJerkTrajectory:
    """Two reaches of 0.52 m and 0.41 m with a rest between (peak speed 0.39 m/s, like the
    thesis recordings at 50 Hz)."""
    return MinimumJerkTrajectory(np.array([[0, 0, 0], [0.15, 0.5, 0.01], [0.15, 0.5, 0.01],
                                           [-0.05, 0.1, 0.0]]), np.array([0, 2.5, 3.5, 5.5]))


def write_recording(path, x, *, stale=0, fmt="thesis"):
    """``x`` (n, 3) as a recorder would store it: thesis format (no timestamps; tool pointing
    down, constant joints but for ``stale`` leading rows 0.3 rad off) or project format with
    ``t = k / RATE``."""
    n = len(x)
    if fmt == "project":
        Trajectory(t=np.arange(n) / RATE, position=x).to_csv(path)
        return path
    joints = np.tile([0.2, -1.6, -1.8, -1.3, 1.57, 0.0], (n, 1))
    joints[:stale] += 0.3
    quat = np.tile([0.0, 1.0, 0.0, 0.0], (n, 1))          # 180° about x: tool z down
    traj = Trajectory(t=np.arange(n) / RATE, position=x, orientation=quat,
                      force=np.zeros((n, 3)), joints=joints)
    write_thesis_recording(traj, path)
    return path


def jittered_samples(seed: int, jitter: float = 0.002):
    """The known path sampled at the jittered instants ``k / RATE + e_k``, e_k ~ N(0, 2 ms)
    (the recorder's implied intervals scatter by 2.4–2.7 ms, docs/real_paths.md), plus 0.02 mm
    noise, placed in front of the robot."""
    mj = known_path()
    rng = np.random.default_rng(seed)
    n = int(round(5.5 * RATE)) + 1
    te = np.sort(np.clip(np.arange(n) / RATE + rng.normal(0.0, jitter, n), 0.0, 5.5))
    return mj, np.array([0.6, -0.2, 0.4]) + mj.evaluate(te) + rng.normal(0, 2e-5, (n, 3))


def test_closed_form_equals_scipys_gaussian_filter_of_the_linear_interpolant():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.01, 0.03, 120))                 # uneven sampling
    x = np.cumsum(rng.normal(0.0, 1e-3, (120, 3)), axis=0)
    p = RecordedPath(t, x, smoothing=0.03)
    h = 1e-4
    tg = np.arange(0.0, p.duration, h)
    lin = np.column_stack([np.interp(tg, p.knots, x[:, i]) for i in range(3)])
    ref = gaussian_filter1d(lin, 0.03 / h, axis=0, mode="nearest", truncate=8.0)
    pos, vel = p.evaluate_many(tg, (0, 1))
    inner = slice(2000, -2000)      # scipy's truncated kernel at the padded ends
    # evaluate gives offsets from time 0: equal up to that constant, to 1e-8 m
    off = (ref - pos)[inner]
    assert np.ptp(off, axis=0).max() < 1e-8
    np.testing.assert_allclose(off[0], x[0], atol=1e-7)     # 4σ before the first sample
    np.testing.assert_allclose(vel[inner], np.gradient(ref, h, axis=0)[inner], atol=1e-6)
    acc = p.evaluate(tg, 2)
    np.testing.assert_allclose(acc[inner], np.gradient(vel, h, axis=0)[inner], atol=1e-4)


def test_no_overshoot_and_speed_bounded_by_the_samples_slopes():
    rng = np.random.default_rng(3)
    t = np.arange(200) / RATE
    x = np.cumsum(rng.normal(0, 2e-3, (200, 3)) * (rng.uniform(size=(200, 1)) < 0.3), axis=0)
    p = RecordedPath(t, x)
    tt = np.linspace(0.0, p.duration, 5000)
    pos, vel = p.evaluate_many(tt, (0, 1))
    pos = pos + x[0] - p.evaluate(0.0)
    w = 8 * DEFAULT_SMOOTHING                       # the kernel's reach
    slope = np.abs(np.diff(x, axis=0)) * RATE
    mid = p.knots[:-1] + 0.5 / RATE
    for k in range(0, len(tt), 25):
        near = np.abs(p.knots - tt[k]) <= w + 1 / RATE
        assert np.all(pos[k] >= x[near].min(axis=0) - 1e-7)   # offsets are taken 4σ early
        assert np.all(pos[k] <= x[near].max(axis=0) + 1e-7)
        seg = np.abs(mid - tt[k]) <= w + 1 / RATE
        assert np.all(np.abs(vel[k]) <= slope[seg].max(axis=0) + 1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jittered_50hz_recording_of_a_minimum_jerk_path_is_reproduced(tmp_path, seed):
    mj, x = jittered_samples(seed)
    f = write_recording(tmp_path / "rec.csv", x)
    p = load_recorded_path(f, "thesis", RATE)
    assert p.meta["stale_rows_dropped"] == 0
    tt = np.arange(0.5, 5.0, 0.002)                 # away from the ends
    tau = tt + p.pad
    pos = p.evaluate(tau)
    vel = p.evaluate(tau, 1)
    # offsets from the first sample: compare against the analytic offsets from its position
    pos_err = np.linalg.norm(pos - (mj.evaluate(tt) - (x[0] - np.array([0.6, -0.2, 0.4]))),
                             axis=1)
    vel_err = np.linalg.norm(vel - mj.evaluate(tt, 1), axis=1)
    assert pos_err.max() <= 1e-3
    assert vel_err.max() <= 0.02
    # a cubic spline through the same samples does not meet the velocity bound (the reason
    # for the interpolant; docs/real_paths.md)
    from scipy.interpolate import CubicSpline

    cs = CubicSpline(np.arange(len(x)) / RATE, x)
    assert np.linalg.norm(cs(tt, 1) - mj.evaluate(tt, 1), axis=1).max() > 0.05


def test_trim_and_scale_are_exact(tmp_path):
    _, x = jittered_samples(0)
    f = write_recording(tmp_path / "rec.csv", x, fmt="project")
    full = load_recorded_path(f)
    part = load_recorded_path(f, trim=[1.0, 4.0])
    k = (np.arange(len(x)) / RATE >= 1.0 - 1e-9) & (np.arange(len(x)) / RATE <= 4.0 + 1e-9)
    np.testing.assert_array_equal(part.samples, x[k])
    assert part.meta["samples"] == int(k.sum()) == 151
    assert part.duration == pytest.approx(3.0 + 2 * part.pad, abs=1e-12)
    assert full.duration == pytest.approx(5.5 + 2 * full.pad, abs=1e-12)
    big = load_recorded_path(f, scale=2.5)
    tt = np.linspace(0.0, full.duration, 777)
    for order in (0, 1, 2):
        np.testing.assert_allclose(big.evaluate(tt, order), 2.5 * full.evaluate(tt, order),
                                   rtol=1e-12, atol=1e-12)   # rounding of 0.5 m sums
    assert np.all(full.evaluate(0.0) == 0.0)
    assert np.abs(full.evaluate([0.0, full.duration], 1)).max() < 1e-4 * 0.4


def test_stale_leading_rows_are_dropped(tmp_path):
    _, x = jittered_samples(1)
    f = write_recording(tmp_path / "rec.csv", x, stale=2)
    p = load_recorded_path(f, "thesis", RATE)
    assert p.meta["stale_rows_dropped"] == 2
    np.testing.assert_array_equal(p.samples, np.loadtxt(f, delimiter=",", skiprows=1)[2:, :3])
    from cocarry.trajectories import read_trajectory

    clean = read_trajectory(write_recording(tmp_path / "ok.csv", x), "thesis", RATE)
    assert stale_leading_rows(clean) == 0


def test_the_thesis_recordings_stale_rows(physical_recordings):
    from cocarry.trajectories import read_trajectory

    n = [stale_leading_rows(read_trajectory(p, "thesis", RATE)) for p in physical_recordings]
    assert n == [2, 1]


def _one_line_error(fn, *words):
    with pytest.raises(CocarryError) as ei:
        fn()
    msg = str(ei.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg
    return msg


def test_bad_recordings_give_one_clear_line(tmp_path):
    _, x = jittered_samples(0)
    short = write_recording(tmp_path / "short.csv", x[:6])
    _one_line_error(lambda: load_recorded_path(short, "thesis", RATE), "too short", "6 samples")
    good = write_recording(tmp_path / "good.csv", x)
    _one_line_error(lambda: load_recorded_path(good, "thesis"), "no timestamps", "rate")
    _one_line_error(lambda: load_recorded_path(good), "no timestamps", "rate")   # auto
    _one_line_error(lambda: load_recorded_path(good, "thesis", RATE, trim=[2.0, 99.0]),
                    "trim [2, 99]", "outside the recording", "5.5")
    _one_line_error(lambda: load_recorded_path(good, "thesis", RATE, trim=[2.0, 2.1]),
                    "too short", "after trimming")
    _one_line_error(lambda: load_recorded_path(tmp_path / "nope.csv", "thesis", RATE),
                    "no such file", "nope.csv")
    lines = good.read_text().splitlines()
    lines[40] = lines[40].replace(lines[40].split(",")[1], " nan", 1)
    bad = tmp_path / "nan.csv"
    bad.write_text("\n".join(lines) + "\n")
    _one_line_error(lambda: load_recorded_path(bad, "thesis", RATE), "non-finite", "row 40")
