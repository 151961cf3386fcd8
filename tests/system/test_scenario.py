"""Scenario schema: validation messages, shipped scenarios, documented keys."""

from __future__ import annotations

from pathlib import Path

import pytest

from cocarry.errors import CocarryError
from cocarry.system import SCHEMA, builtin_names, builtin_scenario, load_scenario
from cocarry.system.builtin import THESIS_CH6
from cocarry.system.scenario import TOP, scenario_from_dict

REPO = Path(__file__).resolve().parents[2]


def _write(tmp_path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_defaults_fill_every_key():
    sc = scenario_from_dict({})
    for table, keys in SCHEMA.items():
        assert set(sc[table]) == set(keys)
    assert sc.duration == pytest.approx(0.5 + 5.0 + 1.5)   # mjt1: delay + 5 s + settle


@pytest.mark.parametrize("text, words", [
    ('[human]\nmas = 2.0\n', ["unknown key 'mas'", "[human]", "mass"]),
    ('colour = "red"\n', ["unknown key 'colour'"]),
    ('[object]\nmass = -3.0\n', ["object.mass", ">= 0"]),
    ('[human]\nmass = [1.0, -2.0, 1.0]\n', ["human.mass", "> 0"]),
    ('[human]\nstiffness = [1.0, 2.0]\n', ["human.stiffness", "3 numbers"]),
    ('[predictor]\nname = "crystal-ball"\n', ["[predictor]", "crystal-ball"]),
    ('[estimator]\nname = "mind-reader"\n', ["[estimator]", "mind-reader"]),
    ('[trajectory]\npreset = "mjt9"\n', ["trajectory.preset", "mjt9"]),
    ('[trajectory]\nwaypoints = [[0, 0, 0], [1, 0, 0]]\n', ["waypoints and", "times"]),
    ('[trajectory]\nwaypoints = [[0, 0, 0], [1, 0, 0]]\ntimes = [0.0, 1.0, 2.0]\n',
     ["2 points", "3"]),
    ('[trajectory]\nwaypoints = [[0, 0, 0], [1, 0, 0]]\ntimes = [1.0, 0.5]\n',
     ["strictly increasing"]),
    ('[object]\nkind = "sofa"\n', ["object.kind", "sofa"]),
    ('[tank]\nmin = 3.0\nmax = 2.0\n', ["tank", "min < max"]),
    ('[sensor]\nnoise = "yes"\n', ["sensor.noise", "true or false"]),
    ('seed = -1\n', ["seed", "non-negative integer"]),
    ('[[human.changes]]\nstiffness = 10.0\n', ["human.changes[0]", "missing key 't'"]),
    ('[[human.changes]]\nt = 1.0\nstiffnes = 10.0\n', ["unknown key 'stiffnes'"]),
    ('[predictor]\nname = "minjerk"\ngain = 1.5\n', ["predictor.gain", "[0, 1]"]),
    ('[predictor]\nname = "minjerk"\n[predictor.settings]\nbogus = 1\n', ["[predictor]",
                                                                          "bogus"]),
])
def test_malformed_scenarios_are_rejected_with_a_clear_message(tmp_path, text, words):
    p = _write(tmp_path, text)
    with pytest.raises(CocarryError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert str(p) in msg
    for w in words:
        assert w in msg, (w, msg)


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(CocarryError, match="not valid TOML"):
        load_scenario(_write(tmp_path, "[human\nmass = 1\n"))
    with pytest.raises(FileNotFoundError):
        load_scenario(tmp_path / "nope.toml")


def test_negative_object_mass_zero_needs_massless():
    with pytest.raises(CocarryError, match="massless"):
        scenario_from_dict({"object": {"kind": "bar", "mass": 0.0}})
    sc = scenario_from_dict({"object": {"kind": "massless", "mass": 0.0}})
    assert sc["object"]["kind"] == "massless"


def test_shipped_scenarios_load_and_thesis_ch6_matches_the_builtin_copy():
    names = builtin_names()
    assert {"thesis-ch6", "push-and-stop"} <= set(names)
    for n in names:
        builtin_scenario(n)
    toml = builtin_scenario("thesis-ch6")
    assert toml.to_dict() == scenario_from_dict(THESIS_CH6).to_dict()
    assert toml["predictor"]["name"].startswith("arx") and toml["predictor"]["horizon"] == 50
    assert toml["estimator"]["name"] == "variable-damping"
    assert toml["trajectory"]["preset"] == "mjt1"


def test_path_is_centred_on_home():
    sc = scenario_from_dict({"trajectory": {"preset": "mjt1"}})
    start = sc.start_position()
    path = sc.intended_path()
    end = start + path.evaluate(path.times[-1])
    # mjt1 moves +0.5 m in x and +0.15 m in z: centred on home, it ends as far past it
    home = sc["robot"]["home"]
    assert (start[0] + end[0]) / 2 == pytest.approx(home[0])
    assert (start[2] + end[2]) / 2 == pytest.approx(home[2])


def test_every_key_is_documented():
    doc = (REPO / "docs" / "system.md").read_text()
    for key in TOP:
        assert f"`{key}`" in doc, key
    for table, keys in SCHEMA.items():
        assert f"`[{table}]`" in doc, table
        for key in keys:
            assert f"`{key}`" in doc, f"{table}.{key}"
