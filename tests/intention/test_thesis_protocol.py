"""The faithful `arx-thesis` under thesis Algorithm 1, and divergence flagging of the protocol."""

import json

import numpy as np
import pytest

from cocarry.cli import main
from cocarry.intention import THESIS_ARX, batch_model, thesis_protocol, thesis_protocol_literal
from cocarry.intention.arx import BatchARX, fit_arx
from cocarry.trajectories import Trajectory, thesis_trajectory


class _Spy:
    """Wraps a batch model and records what Algorithm 1 hands to ``fit`` and ``forecast``."""

    def __init__(self, model):
        self.model = model
        self.fits, self.forecasts = [], []

    def fit(self, y, u):
        self.fits.append((y.copy(), u.copy()))
        return self.model.fit(y, u)

    def forecast(self, fitted, y, u, u_future):
        out = self.model.forecast(fitted, y, u, u_future)
        self.forecasts.append((len(y), u_future.copy(), out.copy()))
        return out


def test_arx_thesis_is_na5_nb1_nk1_unscaled_least_squares():
    model = batch_model("arx-thesis")
    assert isinstance(model, BatchARX)
    assert model.spec == THESIS_ARX
    s = model.spec
    assert (s.na, s.nb, s.nk, s.integrators, s.solver) == (5, 1, 1, 0, "qr")
    tr = thesis_trajectory("mjt1", mass=1.0)
    fitted = model.fit(tr.position[:200], tr.force[:200])
    assert len(fitted) == 3
    assert all(len(m.a) == 5 and len(m.b) == 1 and m.nk == 1 for m in fitted)


def test_algorithm1_refits_on_all_data_so_far_with_its_own_predictions():
    tr = thesis_trajectory("mjt2", mass=1.0)  # 1001 samples
    pos, frc = tr.position, tr.force
    L, min_p = 75, 30  # min_p != L: the refit period must be L; the last block is shorter
    spy = _Spy(batch_model("arx-thesis"))
    res = thesis_protocol(spy, pos, frc, L, min_p=min_p)
    starts = list(range(min_p, len(pos), L))
    # refitted every L samples, each time on *all* samples so far (positions and forces)
    assert [len(y) for y, _ in spy.fits] == starts
    for (y, u), k in zip(spy.fits, starts, strict=True):
        np.testing.assert_array_equal(u, frc[:k])
        np.testing.assert_array_equal(y[:min_p], pos[:min_p])  # the given start
        # after the start the output history is the model's own earlier forecasts, appended
        np.testing.assert_array_equal(y[min_p:], res["prediction"][min_p:k])
    # each forecast gets the forces of its block only, and fills exactly that block
    for (n_past, u_fut, out), k in zip(spy.forecasts, starts, strict=True):
        e = min(k + L, len(pos))
        assert n_past == k
        np.testing.assert_array_equal(u_fut, frc[k:e])
        np.testing.assert_array_equal(out, res["prediction"][k:e])
    assert len(spy.forecasts[-1][1]) == (len(pos) - min_p) % L  # shorter last block
    # an independent transcription of Algorithm 1 with fit_arx + forecast gives the same output
    y = pos[:min_p].copy()
    k = min_p
    while k < len(pos):
        e = min(k + L, len(pos))
        block = [fit_arx(y[:, i], frc[:k, i], THESIS_ARX).forecast(y[:, i], frc[:k, i],
                                                                     frc[k:e, i])
                 for i in range(3)]
        y = np.vstack([y, np.column_stack(block)])
        k = e
    np.testing.assert_array_equal(y, res["prediction"])
    # no measured position after min_p is used: garbage there changes nothing
    garbage = pos.copy()
    garbage[min_p:] = np.random.default_rng(0).normal(size=garbage[min_p:].shape)
    res2 = thesis_protocol(batch_model("arx-thesis"), garbage, frc, L, min_p=min_p)
    np.testing.assert_array_equal(res2["prediction"], res["prediction"])


def test_known_cell_mjt1_x_L50_reproduced_by_the_command(tmp_path):
    # `cocarry experiment thesis-prediction` Table 3.2, mjt1 x, L = 50: arx-thesis about
    # −2.4e-6 m here (the thesis printed 0.0214 m). The na = 5 fit is ill-conditioned
    # (cond ≈ 1e16): run as intended it is either exact to a few µm or diverges, and which one
    # depends on the BLAS's rounding (this machine's OpenBLAS kernel: −2.4e-6; OPENBLAS_CORETYPE=
    # Haswell or Zen: −3.8e-6; Sandybridge: diverges). The property is checked, not the digits.
    tr = thesis_trajectory("mjt1", mass=1.0)
    csv = Trajectory(t=tr.t, position=tr.position, force=tr.force).to_csv(tmp_path / "mjt1.csv")
    out = tmp_path / "t.json"
    assert main(["predict", "--input", str(csv), "--method", "arx-thesis", "--horizon", "50",
                 "--protocol", "thesis", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["min_p"] == 50
    err = data["axes"]["x"]["max_abs_error"]
    if data["diverged"]:
        assert "x" in data["diverged_axes"]
    else:
        assert 0 < abs(err) < 1e-4          # thousands of times below the thesis' 0.0214 m
    assert data["axes"]["y"]["max_abs_error"] == 0.0  # mjt1 does not move in y


class _Constant:
    """A fake batch model forecasting a constant per axis (finite, possibly huge)."""

    def __init__(self, value):
        self.value = np.asarray(value, dtype=float)

    def fit(self, y, u):
        return None

    def forecast(self, fitted, y, u, u_future):
        return np.tile(self.value, (len(u_future), 1))


def test_finite_blowup_is_flagged_as_divergence():
    n = 200
    pos = np.zeros((n, 3))
    pos[:, 0] = np.linspace(0.0, 0.5, n)  # ptp 0.5 m -> bound 1e3 * 1.5 m on x
    frc = np.zeros((n, 3))
    ok = thesis_protocol(_Constant([1400.0, 900.0, 0.0]), pos, frc, 20)
    assert not ok["diverged"] and ok["diverged_axes"] == []
    assert np.isfinite(ok["stats"]["x"]["rmse"])
    bad = thesis_protocol(_Constant([1600.0, 0.0, 3.3e24]), pos, frc, 20)
    assert bad["diverged"] and bad["diverged_axes"] == ["x", "z"]
    assert bad["stats"]["x"]["max_abs_error"] == np.inf
    assert bad["stats"]["z"]["rmse"] == np.inf
    assert bad["stats"]["y"]["rmse"] == 0.0  # a sane axis keeps its statistics


def test_mjt1_L75_blowups_are_reported_as_diverged():
    # with this machine's OpenBLAS kernel the refitted na = 5 model of mjt1 z is unstable at
    # L = 75: the forecast reaches ~3e24 m without overflowing (it used to appear in the table
    # as an ordinary number). Which axis blows up depends on the BLAS's rounding (other
    # OpenBLAS kernels: none at L = 75), so every axis is checked for consistency: a forecast
    # beyond 1e3 x the axis' range is flagged and its statistics are inf, any other is finite
    # and tiny. (test_finite_blowup_is_flagged_as_divergence checks the rule on a fake model.)
    tr = thesis_trajectory("mjt1", mass=1.0)
    with np.errstate(all="ignore"):
        res = thesis_protocol(batch_model("arx-thesis"), tr.position, tr.force, 75)
    for i, ax in enumerate("xyz"):
        peak = np.nanmax(np.abs(res["prediction"][:, i]))
        if ax in res["diverged_axes"]:
            assert res["stats"][ax]["max_abs_error"] == np.inf
            assert not np.isfinite(peak) or peak > 1e3 * (np.ptp(tr.position[:, i]) + 1.0)
        else:
            assert peak < 10.0 and abs(res["stats"][ax]["max_abs_error"]) < 1e-4
    assert res["diverged"] == bool(res["diverged_axes"])


def test_literal_algorithm1_bookkeeping_as_printed():
    # the loop as printed: min_p + 1 start samples; the first forecast is driven by the start
    # forces again; the force arriving at each forecast iteration is dropped
    n, L, min_p = 130, 20, 20
    frc = np.arange(n, dtype=float)[:, None] * np.ones(3)  # force = its own sample index
    pos = np.random.default_rng(1).normal(size=(n, 3))
    spy = _Spy(batch_model("arx-thesis"))
    res = thesis_protocol_literal(spy, pos, frc, L, min_p=min_p)
    assert res["start"] == min_p + 1 and res["min_p"] == min_p
    fut = [u[:, 0].astype(int).tolist() for _, u, _ in spy.forecasts]
    assert fut[0] == list(range(0, L))                      # start forces reused
    assert fut[1] == list(range(L + 1, 2 * L + 1))          # sample L went to the start lists
    assert fut[2] == list(range(2 * L + 2, 3 * L + 2))      # sample 2L+1 dropped
    # the model is refitted on the growing lists: start, then forecasts with their forces
    (y0, u0), (y1, u1) = spy.fits[:2]
    np.testing.assert_array_equal(y0, pos[: min_p + 1])
    np.testing.assert_array_equal(u1[:, 0], np.r_[np.arange(min_p + 1), np.arange(L)])
    np.testing.assert_array_equal(y1[min_p + 1:], spy.forecasts[0][2])
    # 130 incoming forces: forecasts at samples 20, 41, 62, 83, 104, 125 (every L + 1); the
    # list (21 + 6 · 20 = 141 rows) runs ahead of the data and is cut at n for the comparison
    assert len(spy.forecasts) == 6 and res["prediction"].shape == (n, 3)
    # the two switches remove the two effects
    spy2 = _Spy(batch_model("arx-thesis"))
    thesis_protocol_literal(spy2, pos, frc, L, min_p=min_p, reuse_start_forces=False,
                            drop_force_at_forecast=False)
    fut2 = [u[:, 0].astype(int).tolist() for _, u, _ in spy2.forecasts]
    assert fut2[0] == list(range(min_p + 1, min_p + 1 + L))
    assert fut2[1] == list(range(min_p + 1 + L, min_p + 1 + 2 * L))


def test_literal_loop_reproduces_the_thesis_cells(tmp_path):
    # with the loop as printed, arx-thesis reproduces the thesis' centimetre errors
    # (`cocarry experiment thesis-prediction --hypotheses`, row `literal`)
    from cocarry.intention import thesis_tables

    thesis = thesis_tables()
    tr = thesis_trajectory("mjt2", mass=1.0)
    for L in (75, 100):
        res = thesis_protocol_literal(batch_model("arx-thesis"), tr.position, tr.force, L)
        for ax in "xz":
            for kind, key in (("max_error", "max_abs_error"), ("end_error", "end_error")):
                assert res["stats"][ax][key] == pytest.approx(
                    thesis[kind]["mjt2"][ax][str(L)], rel=0.05)
        assert res["stats"]["y"]["max_abs_error"] == 0.0
    # ... and the command gives the same, e.g. mjt1 x mean error at L = 50 (thesis 0.0122 m)
    tr1 = thesis_trajectory("mjt1", mass=1.0)
    csv = Trajectory(t=tr1.t, position=tr1.position, force=tr1.force).to_csv(tmp_path / "m.csv")
    out = tmp_path / "l.json"
    assert main(["predict", "--input", str(csv), "--method", "arx-thesis", "--horizon", "50",
                 "--protocol", "thesis-literal", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["protocol"] == "thesis-literal" and data["min_p"] == 50
    assert data["axes"]["x"]["mean_error"] == pytest.approx(0.0122, rel=0.05)
