"""Your own predictor / estimator object in the 500 Hz loop (run_scenario(predictor=...),
register_predictor / register_estimator): called back every cycle, with its own horizon."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.errors import CocarryError
from cocarry.impedance import ImpedanceEstimate, register_estimator
from cocarry.intention import register_predictor
from cocarry.system import run_scenario, scenario_from_dict

DT = 0.002


class KalmanCA:
    """Constant-acceleration Kalman filter per axis on the measured TCP position; predicts
    ``p + v T + a T² / 2`` with ``T = horizon · dt``. Written here, not in the package: it
    uses only the documented interface (horizon, reset(x0), step(x, f))."""

    def __init__(self, horizon: int, dt: float = DT, q: float = 50.0, r: float = 1e-8):
        self.horizon, self.dt = int(horizon), dt
        F = np.eye(3)
        F[0, 1], F[1, 2], F[0, 2] = dt, dt, dt * dt / 2
        G = np.array([[dt ** 3 / 6], [dt * dt / 2], [dt]])
        self.F, self.Q, self.r = F, q * (G @ G.T), r
        self.calls = 0

    def reset(self, x0):
        self.s = np.zeros((3, 3))            # rows p, v, a; columns the axes
        self.s[0] = x0
        self.P = np.diag([1e-8, 1e-4, 1e-2])  # shared by the axes (same model, same noise)

    def step(self, x, f):
        self.calls += 1
        s = self.F @ self.s
        P = self.F @ self.P @ self.F.T + self.Q
        k = P[:, 0] / (P[0, 0] + self.r)
        self.s = s + np.outer(k, np.asarray(x) - s[0])
        self.P = P - np.outer(k, P[0])
        T = self.horizon * self.dt
        return self.s[0] + self.s[1] * T + self.s[2] * (T * T / 2)


def _scenario(**predictor):
    # a straight, nearly constant-velocity hand path: 0.3 m along x in 2 s through evenly
    # spaced via points (minimum jerk: at rest only at the ends), no sensor noise
    pts = [[0.05 * i, 0.0, 0.0] for i in range(7)]
    raw = {"name": "plugin-test", "seed": 0,
           "trajectory": {"waypoints": pts, "times": [i / 3 for i in range(7)],
                          "start_delay": 0.2, "settle": 0.3},
           "sensor": {"noise": False},
           "predictor": {"name": "none", "horizon": 50, "gain": 1.0, "leak": 0.0,
                         "max_lead": 0.05, **predictor},
           "estimator": {"name": "constant"}}
    return scenario_from_dict(raw, source="<plugin-test>")


def _cruise(r):
    t = r.log["t"]
    return (t > 0.8) & (t < 1.8)         # the cruise phase, well inside the motion


def test_a_kalman_object_predicts_in_the_loop_with_its_own_horizon():
    H = 10                               # the scenario says 50: the object's must be used
    kf = KalmanCA(H)
    r = run_scenario(_scenario(), predictor=kf)
    assert r.metrics["stable"] and r.metrics["fault"] == ""
    n = len(r.log["t"])
    assert kf.calls == n                 # called back once per cycle by the compiled loop
    assert r.info["predictor"] == "KalmanCA" == r.metrics["predictor"]
    assert "estimator" not in r.metrics            # the scenario's own: scenario.json says it
    x, xh = r.log["tcp"], r.log["x_hat"]
    c = np.flatnonzero(_cruise(r))
    v = np.gradient(x, DT, axis=0)
    assert np.mean(v[c, 0]) > 0.1        # it did move at cruise speed
    # closed-loop prediction error against where the TCP really was H samples later: a fifth
    # of holding the position (the distance covered in H samples, ~2.5 mm)
    err = np.linalg.norm(xh[c] - x[c + H], axis=1)
    hold = np.linalg.norm(x[c] - x[c + H], axis=1)
    assert np.sqrt(np.mean(err ** 2)) < 0.2 * np.sqrt(np.mean(hold ** 2))
    # the velocity conversion uses the object's horizon: with gain 1 and no leak p_d moves
    # with (x̂ − x)/(H dt) ≈ the TCP's velocity (with the scenario's 50 it would be a fifth)
    vd = np.gradient(r.log["p_d"][:, 0], DT)
    assert np.mean(vd[c]) == pytest.approx(np.mean(v[c, 0]), rel=0.15)


class FixedDamping:
    """An estimator object: always the same impedance."""

    def __init__(self, damping: float):
        self.damping, self.calls = damping, 0

    def reset(self):
        self.calls = 0

    def step(self, x, f):
        self.calls += 1
        d = np.full(3, self.damping)
        return ImpedanceEstimate(mass=np.full(3, 3.0), damping=d, stiffness=np.zeros(3))


def test_an_estimator_object_sets_the_admittance_every_cycle():
    est = FixedDamping(27.5)
    r = run_scenario(_scenario(), estimator=est)
    assert est.calls == len(r.log["t"])
    assert r.info["estimator"] == "FixedDamping"
    np.testing.assert_allclose(r.log["adm_damping"][5:], 27.5)


class Failing(KalmanCA):
    def step(self, x, f):
        if self.calls >= 100:
            raise RuntimeError("boom at 100")
        return super().step(x, f)


def test_an_exception_in_the_callback_stops_the_run_with_its_message():
    with pytest.raises(CocarryError, match="Failing.*boom at 100"):
        run_scenario(_scenario(), predictor=Failing(10))


def test_registered_names_work_in_a_scenario_and_are_listed():
    register_predictor("kf-ca-test", lambda horizon, dt, q=50.0: KalmanCA(horizon, dt, q=q))
    register_estimator("fixed-test", lambda dt, damping=20.0: FixedDamping(damping))
    scen = _scenario(name="kf-ca-test", horizon=10, settings={"q": 40.0}).replace(
        estimator={"name": "fixed-test", "settings": {"damping": 22.0}})
    from cocarry.system.pipeline import Pipeline

    pipe = Pipeline(scen)
    assert pipe.predictor.obj.horizon == 10 and pipe.predictor.name == "kf-ca-test"
    assert pipe.estimator.obj.damping == 22.0
    with pytest.raises(CocarryError) as exc:
        _scenario(name="kf-cb")
    msg = str(exc.value)
    for name in ("none", "oracle", "oracle-freehand", "minjerk-rates", "human-inverse",
                 "kf-ca-test"):
        assert name in msg
    with pytest.raises(CocarryError) as exc:
        _scenario().replace(estimator={"name": "nope", "settings": {}})
    assert "constant" in str(exc.value) and "fixed-test" in str(exc.value)
    with pytest.raises(CocarryError, match="built-in"):
        register_predictor("cv", KalmanCA)
    with pytest.raises(CocarryError, match="bad settings"):
        _scenario(name="kf-ca-test", settings={"nope": 1})


def test_an_object_without_the_interface_is_rejected():
    with pytest.raises(CocarryError, match="reset"):
        run_scenario(_scenario(), predictor=object())
    with pytest.raises(CocarryError, match="dt"):
        run_scenario(_scenario(), predictor=KalmanCA(10, dt=0.004))


def test_the_docs_kalman_example_is_this_predictor():
    """docs/api.md's KalmanCA block runs and predicts what the class above predicts."""
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "api.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", doc, re.S) if "class KalmanCA" in b)
    ns: dict = {}
    exec(block, ns)                                  # noqa: S102 - the docs' own example
    t = np.arange(400) * DT
    x = np.column_stack([0.1 * t + 0.2 * t ** 2, np.sin(t), 0.3 + 0 * t])
    a, b = KalmanCA(20), ns["KalmanCA"](20)
    a.reset(x[0])
    b.reset(x[0])
    for xk in x:
        np.testing.assert_allclose(b.step(xk, np.zeros(3)), a.step(xk, np.zeros(3)))
    assert abs(a.step(x[-1], np.zeros(3))[0] - x[-1, 0]) > 1e-3   # it does extrapolate


_USER_MODULE = '''
import numpy as np
from cocarry.impedance import ImpedanceEstimate


class Lead:
    """Predicts x + v·H·dt from the last two samples (a user's file outside the package)."""

    def __init__(self, horizon, dt, k=1.0):
        self.horizon, self.dt, self.k = horizon, dt, k

    def reset(self, x0):
        self.prev = np.asarray(x0, float)

    def step(self, x, f):
        v = (x - self.prev) / self.dt
        self.prev = np.asarray(x, float)
        return x + self.k * v * self.horizon * self.dt


class Fixed:
    def __init__(self, dt, damping=20.0):
        self.damping = damping

    def reset(self):
        pass

    def step(self, x, f):
        return ImpedanceEstimate(mass=np.full(3, 3.0), damping=np.full(3, self.damping),
                                 stiffness=np.zeros(3))
'''


def test_module_attribute_and_entry_point_names_work_in_a_scenario(tmp_path, monkeypatch):
    from cocarry.intention import predictor_names
    from cocarry.system.pipeline import Pipeline

    (tmp_path / "user_plugins_mod.py").write_text(_USER_MODULE)
    dist = tmp_path / "user_plugins-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: user-plugins\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[cocarry.predictors]\nlead-ep = user_plugins_mod:Lead\n"
        "[cocarry.estimators]\nfixed-ep = user_plugins_mod:Fixed\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    by_module = _scenario(name="user_plugins_mod:Lead", horizon=7, settings={"k": 0.5}).replace(
        estimator={"name": "user_plugins_mod:Fixed", "settings": {"damping": 31.0}})
    pipe = Pipeline(by_module)
    assert pipe.predictor.obj.k == 0.5 and pipe.predictor.horizon == 7
    assert pipe.estimator.obj.damping == 31.0
    assert "lead-ep" in predictor_names()
    by_entry_point = _scenario(name="lead-ep", horizon=5).replace(
        estimator={"name": "fixed-ep"})
    pipe = Pipeline(by_entry_point)
    assert type(pipe.predictor.obj).__name__ == "Lead" and pipe.predictor.horizon == 5
    assert type(pipe.estimator.obj).__name__ == "Fixed"
    # the pipeline's predictor is the object: one step through its Python interface
    pipe.predictor.reset(np.zeros(3))
    np.testing.assert_allclose(pipe.predictor.step([0.001, 0, 0], np.zeros(3)),
                               [0.001 + 0.001 / DT * 5 * DT, 0, 0])
    with pytest.raises(CocarryError, match="cannot import module 'no_such_mod'"):
        _scenario(name="no_such_mod:X")
    with pytest.raises(CocarryError, match="has no 'Nope'"):
        _scenario(name="user_plugins_mod:Nope")


def test_cocarry_predict_runs_a_predictor_from_a_user_file(tmp_path, monkeypatch):
    """`cocarry predict --method module:attribute` with typed --set, next to a built-in."""
    import json

    from cocarry.cli import main
    from cocarry.trajectories import Trajectory, thesis_trajectory

    (tmp_path / "user_pred_cli.py").write_text(_USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    tr = thesis_trajectory("mjt2", mass=5.0)
    csv = Trajectory(t=tr.t, position=tr.position, force=tr.force).to_csv(tmp_path / "m.csv")
    res = {}
    for method, extra in (("user_pred_cli:Lead", ["--set", "k=1.0"]), ("cv", [])):
        out = tmp_path / f"{method.replace(':', '_')}.json"
        assert main(["predict", "--input", str(csv), "--method", method, "--horizon", "10",
                     *extra, "--json", str(out)]) == 0
        res[method] = json.loads(out.read_text())
    own, cv = res["user_pred_cli:Lead"], res["cv"]
    assert own["method"] == "user_pred_cli:Lead" and own["n_samples"] == tr.n_samples
    # a two-sample velocity extrapolation: worse than holding still would be ~H·v, close to cv
    rmse = own["axes"]["x"]["rmse"]
    assert 0 < rmse < 3 * cv["axes"]["x"]["rmse"] + 1e-6
    # --set is typed from the factory's signature; a wrong key or the thesis protocol is refused
    assert main(["predict", "--input", str(csv), "--method", "user_pred_cli:Lead",
                 "--horizon", "10", "--set", "nope=1"]) == 2
    assert main(["predict", "--input", str(csv), "--method", "user_pred_cli:Lead",
                 "--horizon", "10", "--protocol", "thesis"]) == 2
    assert main(["predict", "--input", str(csv), "--method", "oracle", "--horizon", "10"]) == 2


def test_cocarry_estimate_runs_an_estimator_from_a_user_file(tmp_path, monkeypatch):
    """`cocarry estimate --method module:attribute`: the user's online steps over the file."""
    import json

    from cocarry.cli import main
    from cocarry.trajectories import Trajectory, thesis_trajectory

    (tmp_path / "user_est_cli.py").write_text(_USER_MODULE + '''

class Late(Fixed):
    """No estimate for the first 100 samples, then a damping growing with the sample count."""

    def reset(self):
        self.n = 0

    def step(self, x, f):
        self.n += 1
        return None if self.n <= 100 else ImpedanceEstimate(
            mass=np.full(3, 3.0), damping=np.full(3, float(self.n)), stiffness=np.zeros(3))
''')
    monkeypatch.syspath_prepend(str(tmp_path))
    tr = thesis_trajectory("mjt2", mass=5.0)
    csv = Trajectory(t=tr.t, position=tr.position, force=tr.force).to_csv(tmp_path / "m.csv")
    out = tmp_path / "e.json"
    assert main(["estimate", "--input", str(csv), "--method", "user_est_cli:Late",
                 "--json", str(out), "--plot", str(tmp_path / "e.png")]) == 0
    d = json.loads(out.read_text())
    assert d["method"] == "user_est_cli:Late" and d["warnings"] == []
    assert d["axes"]["y"]["damping"] == float(tr.n_samples)       # the last step's estimate
    assert d["axes"]["x"]["stiffness"] == 0.0
    assert main(["estimate", "--input", str(csv), "--method", "nope",
                 "--json", str(out)]) == 2
