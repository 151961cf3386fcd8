"""The faithful `arx-thesis` under thesis Algorithm 1, and divergence flagging of the protocol."""

import json

import numpy as np
import pytest

from cocarry.cli import main
from cocarry.intention import THESIS_ARX, batch_model, thesis_protocol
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
    # `cocarry experiment thesis-prediction` Table 3.2, mjt1 x, L = 50: arx-thesis −2.4e-6 m
    # (the thesis printed 0.0214 m). The na = 5 fit is ill-conditioned (cond ≈ 1e16), so the
    # value is checked to 25 %, not to the last digit.
    tr = thesis_trajectory("mjt1", mass=1.0)
    csv = Trajectory(t=tr.t, position=tr.position, force=tr.force).to_csv(tmp_path / "mjt1.csv")
    out = tmp_path / "t.json"
    assert main(["predict", "--input", str(csv), "--method", "arx-thesis", "--horizon", "50",
                 "--protocol", "thesis", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["min_p"] == 50 and data["diverged"] is False
    assert data["axes"]["x"]["max_abs_error"] == pytest.approx(-2.44e-6, rel=0.25)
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


def test_mjt1_z_L75_blowup_is_reported_as_diverged():
    # the refitted na = 5 model of mjt1 z is unstable at L = 75: the forecast reaches ~3e24 m
    # without overflowing; it used to appear in the table as an ordinary number
    tr = thesis_trajectory("mjt1", mass=1.0)
    with np.errstate(all="ignore"):
        res = thesis_protocol(batch_model("arx-thesis"), tr.position, tr.force, 75)
    assert np.nanmax(np.abs(res["prediction"][:, 2])) > 1e20
    assert res["diverged"] and res["diverged_axes"] == ["z"]
    assert res["stats"]["z"]["max_abs_error"] == np.inf
    assert abs(res["stats"]["x"]["max_abs_error"]) < 1e-5  # x stayed stable
