"""The F/T offset guard in simulation: a sensor offset step with the human holding still stops the
run within a few cycles; a slow drift that walks the robot is caught by the creep rule; sensor
noise (even several times the UR10e's) and the shipped scenarios' hands do not trigger it."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.system import builtin_scenario, run_scenario

T_BIAS = 1.5
STILL = {"waypoints": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], "times": [0.0, 1.0],
         "start_delay": 0.0, "settle": 0.0}


def _moved_after(result, t0):
    t, x = result.log["t"], result.log["tcp"]
    k = int(np.searchsorted(t, t0))
    return float(np.max(np.linalg.norm(x[k:] - x[k], axis=1))) if k < len(t) else 0.0


@pytest.mark.parametrize("base", ["push-and-stop", "thesis-ch6"])
@pytest.mark.parametrize("force", [[5.0, 0.0, 0.0], [0.0, -5.0, 0.0], [0.0, 0.0, 5.0]])
def test_a_5_N_offset_step_with_the_human_still_stops_the_run(base, force):
    sc = builtin_scenario(base).replace(trajectory=STILL, duration=4.0,
                                        sensor={"bias": [{"t": T_BIAS, "force": force}]})
    r = run_scenario(sc)
    assert "F/T offset changed" in r.metrics["fault"] and "re-zero" in r.metrics["fault"]
    assert r.log["t"][-1] < T_BIAS + 0.02           # within a few cycles of the step
    assert _moved_after(r, T_BIAS - 0.01) < 0.05     # the bound; in fact < 1 mm
    # the same run without the guard: the robot is pushed off by the offset (held by the
    # human's stiffness, or, for some directions in thesis-ch6, up to the 100 N force limit)
    free = run_scenario(sc.replace(guard={"enabled": False}))
    assert "F/T offset" not in free.metrics["fault"]
    assert _moved_after(free, T_BIAS - 0.01) > 0.005


def test_a_slow_drift_that_walks_the_robot_is_stopped_by_the_creep_rule():
    # a slack hand (no stiffness, no damping: nothing holds the robot back) and a sensor offset
    # drifting by 0.3 N/s in steps of 6 mN, far below the step test's threshold
    drift = [{"t": T_BIAS + 0.02 * k, "force": [0.3 * 0.02, 0.0, 0.0]} for k in range(400)]
    sc = builtin_scenario("push-and-stop").replace(
        trajectory=STILL, duration=10.0, sensor={"bias": drift},
        human={"stiffness": [0.0] * 3, "damping": [0.0] * 3}, guard={"creep": True})
    r = run_scenario(sc)
    assert "steady force" in r.metrics["fault"] and "re-zero" in r.metrics["fault"]
    # off by default (a hand at a steady pace gives the same signal)
    assert run_scenario(sc.replace(guard={"creep": False})).metrics["fault"] == ""
    free = run_scenario(sc.replace(guard={"enabled": False}))
    assert free.metrics["fault"] == ""
    assert _moved_after(free, T_BIAS) > _moved_after(r, T_BIAS) + 0.05


def test_a_noisy_sensor_at_rest_does_not_trigger_the_step_test():
    # 1.2 N noise per axis (3-6 times the UR10e's): the step statistic's standard deviation is
    # ~0.95 N per axis, so a fixed 3 N threshold would fire within a second; the threshold adapts
    # to six standard deviations of the noise measured at rest
    sc = builtin_scenario("push-and-stop").replace(
        trajectory=STILL, duration=8.0, seed=11,
        sensor={"noise_std": [1.2, 1.2, 1.2]})
    r = run_scenario(sc)
    assert r.metrics["fault"] == ""
    # and a step well above that noise is still caught
    hit = run_scenario(sc.replace(sensor={"noise_std": [1.2, 1.2, 1.2],
                                          "bias": [{"t": 4.0, "force": [15.0, 0.0, 0.0]}]}))
    assert "F/T offset changed" in hit.metrics["fault"]
    assert hit.log["t"][-1] < 4.02


def test_the_robot_s_own_acceleration_at_rest_speed_is_not_an_offset_step():
    # arx-online's first forecasts start the robot hard (4 m/s² commanded at 0.79 s while the TCP
    # is still below the rest speed): the bar's inertia steps the raw force by 3.7 N within
    # 20 ms, which the step test took for a sensor offset before it required a calm command
    from cocarry.system.scenario import scenario_from_dict

    d = builtin_scenario("thesis-ch6").to_dict()
    d["predictor"] = {"name": "arx-online", "horizon": 50}
    d["duration"] = 2.0
    r = run_scenario(scenario_from_dict(d))
    assert "F/T offset" not in r.metrics["fault"]
    assert r.log["t"][-1] > 1.99
