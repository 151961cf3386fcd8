"""Dotted scenario keys (cocarry.system.overrides): what a study, the tuner and --set apply."""

from __future__ import annotations

import json
import tomllib

import pytest

from cocarry.errors import CocarryError
from cocarry.system import builtin_names, builtin_scenario, scenario_from_dict
from cocarry.system.overrides import apply_overrides, check_key, parse_assignment, scenario_toml


def test_dotted_keys_change_only_what_they_name():
    base = builtin_scenario("thesis-ch6")
    s = apply_overrides(base, {"human.mass": 1.2, "admittance.damping": [5.0, 6.0, 7.0],
                               "seed": 9, "predictor.settings.stagger": False})
    assert s["human"]["mass"] == [1.2, 1.2, 1.2]          # one number for the three axes
    assert s["admittance"]["damping"] == [5.0, 6.0, 7.0]
    assert s.seed == 9 and s["predictor"]["settings"] == {"stagger": False}
    d0, d1 = base.to_dict(), s.to_dict()
    for k in ("human", "admittance", "seed", "predictor"):
        d0.pop(k), d1.pop(k)
    assert d0 == d1
    assert base["human"]["mass"] == [2.0, 2.0, 2.0]        # the original is untouched


@pytest.mark.parametrize("over, words", [
    ({"human.mas": 1.0}, ["'human.mas'", "[human] has no key 'mas'", "mass"]),
    ({"humans.mass": 1.0}, ["'humans.mass'", "no table [humans]"]),
    ({"colour": 1.0}, ["unknown scenario key 'colour'"]),
    ({"human": 1.0}, ["'human' is a table"]),
    ({"human.mass.x": 1.0}, ["not a table of settings"]),
    ({"human.mass": -1.0}, ["human.mass", "> 0"]),
    ({"human.mass": float("nan")}, ["human.mass", "finite"]),
    ({"object.kind": "sofa"}, ["object.kind", "sofa"]),
])
def test_bad_keys_and_values_name_the_problem(over, words):
    with pytest.raises(CocarryError) as e:
        apply_overrides(builtin_scenario("thesis-ch6"), over, source="here")
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_assignments_parse_toml_values_and_bare_words():
    assert parse_assignment("human.mass=1.5") == ("human.mass", 1.5)
    assert parse_assignment("admittance.damping=[1, 2, 3]") == ("admittance.damping", [1, 2, 3])
    assert parse_assignment("sensor.noise=false") == ("sensor.noise", False)
    assert parse_assignment("predictor.name=minjerk") == ("predictor.name", "minjerk")
    assert parse_assignment('predictor.name="arx"') == ("predictor.name", "arx")
    for bad, word in (("human.mass", "KEY=VALUE"), ("human.mass=", "empty"),
                      ("human.mas=1", "'human.mas'"), ("human.mass=[1,", "not a valid TOML"),
                      ("human.mass=nan", "NaN")):
        with pytest.raises(CocarryError, match=word):
            parse_assignment(bad)
    assert check_key("predictor.settings.window") == ("predictor", "settings", "window")


@pytest.mark.parametrize("name", builtin_names())
def test_scenario_toml_reads_back_to_the_same_scenario(name):
    s = builtin_scenario(name)
    s = apply_overrides(s, {"description": 'quote " and back\\slash · µ'})
    again = scenario_from_dict(tomllib.loads(scenario_toml(s, header="a\nb")))
    assert json.dumps(again.to_dict(), sort_keys=True) == json.dumps(s.to_dict(), sort_keys=True)


def test_simulate_set_changes_the_run(tmp_path):
    from cocarry.cli import main

    out = tmp_path / "run"
    rc = main(["simulate", "--scenario", "fast-lateral", "--set", "duration=0.2",
               "--set", "human.stiffness=800", "--set", "predictor.name=none",
               "--no-plots", "--no-csv", "--quiet", "--out", str(out)])
    assert rc == 0
    scen = json.loads((out / "scenario.json").read_text())
    assert scen["human"]["stiffness"] == [800.0] * 3 and scen["duration"] == 0.2
    assert json.loads((out / "metrics.json").read_text())["simulated_time"] == pytest.approx(0.2)
    assert main(["simulate", "--scenario", "fast-lateral", "--set", "human.stifness=1",
                 "--quiet", "--out", str(out)]) == 2
