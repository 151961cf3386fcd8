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


# ------------------------------------------------------------------ --set on every run command
def _run_json(folder):
    return json.loads((folder / "run.json").read_text())


def test_simulate_set_records_the_overrides_in_the_run_folder(tmp_path):
    """Issue 18's contract: thesis-ch6 with a new damping and another predictor runs, and the
    run folder says which keys were changed."""
    from cocarry.cli import main
    from cocarry.system import load_run

    out = tmp_path / "run"
    rc = main(["simulate", "--scenario", "thesis-ch6", "--set", "admittance.damping=10",
               "--set", "predictor.name=cv", "--set", "duration=0.2",
               "--no-plots", "--no-csv", "--quiet", "--out", str(out)])
    assert rc == 0
    run = _run_json(out)
    assert run["status"] == "complete"
    assert run["overrides"] == {"admittance.damping": 10, "predictor.name": "cv",
                                "duration": 0.2}
    scen = json.loads((out / "scenario.json").read_text())
    # the ARX's settings (stagger) were dropped with its name: cv runs with its own defaults
    assert scen["predictor"]["name"] == "cv" and scen["predictor"]["settings"] == {}
    assert scen["admittance"]["damping"] == [10.0] * 3
    assert load_run(out).info["overrides"] == run["overrides"]


def test_a_new_component_name_resets_its_settings_unless_given():
    base = builtin_scenario("thesis-ch6")
    assert base["predictor"]["settings"]      # stagger
    assert apply_overrides(base, {"predictor.name": "cv"})["predictor"]["settings"] == {}
    same = apply_overrides(base, {"predictor.name": base["predictor"]["name"]})
    assert same["predictor"]["settings"] == base["predictor"]["settings"]
    given = apply_overrides(base, {"predictor.name": "arx", "predictor.settings.stagger": True})
    assert given["predictor"]["settings"] == {"stagger": True}


def test_demo_accepts_set_and_records_it(tmp_path):
    from cocarry.cli import main

    out = tmp_path / "demo"
    assert main(["demo", "--set", "duration=0.2", "--set", "predictor.name=none",
                 "--no-animation", "--quiet", "--out", str(out)]) == 0
    assert _run_json(out)["overrides"] == {"duration": 0.2, "predictor.name": "none"}
    assert json.loads((out / "scenario.json").read_text())["predictor"]["name"] == "none"


def test_dry_run_accepts_set_and_records_it(tmp_path):
    from cocarry.cli import main

    out = tmp_path / "dry"
    assert main(["run", "--dry-run", "--no-realtime", "--scenario", "fast-lateral",
                 "--set", "duration=0.2", "--set", "admittance.damping=20", "--no-plots",
                 "--quiet", "--out", str(out)]) == 0
    assert _run_json(out)["overrides"] == {"duration": 0.2, "admittance.damping": 20}
    assert json.loads((out / "scenario.json").read_text())["admittance"]["damping"] == [20.0] * 3


def test_run_folder_without_set_records_no_overrides(tmp_path):
    from cocarry.cli import main

    out = tmp_path / "dry"
    assert main(["run", "--dry-run", "--no-realtime", "--scenario", "fast-lateral",
                 "--duration", "0.2", "--no-plots", "--quiet", "--out", str(out)]) == 0
    assert _run_json(out)["overrides"] == {}


def test_bench_accepts_set(tmp_path, capsys):
    from cocarry.cli import main

    js = tmp_path / "bench.json"
    assert main(["bench", "--scenario", "fast-lateral", "--set", "duration=0.2",
                 "--set", "predictor.name=none", "--repeat", "1", "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    assert res["overrides"] == {"duration": 0.2, "predictor.name": "none"}
    assert "with --set duration=0.2 predictor.name='none'" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["simulate", "--scenario", "thesis-ch6"],
    ["demo", "--no-animation"],
    ["run", "--dry-run", "--no-realtime", "--scenario", "thesis-ch6"],
    ["bench", "--scenario", "thesis-ch6"],
    ["bench", "--all"],
])
def test_a_bad_set_key_is_a_one_line_error_naming_it(argv, tmp_path, capsys):
    from cocarry.cli import main

    rc = main([*argv, "--set", "admitance.damping=10", "--quiet", "--out", str(tmp_path / "x")]
              if argv[0] in ("simulate", "demo", "run") else
              [*argv, "--set", "admitance.damping=10"])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'admitance.damping'" in err
    assert not (tmp_path / "x").exists()        # refused before the run folder was made


def test_a_set_admittance_damping_that_the_estimator_overrides_is_noted(tmp_path, capsys):
    # thesis-ch6's variable damping sets D from its first estimate on: --set admittance.damping
    # is only the start value, and the run says so (with a constant estimator it says nothing)
    from cocarry.cli import main

    argv = ["simulate", "--scenario", "thesis-ch6", "--no-plots", "--no-csv", "--quiet",
            "--set", "duration=0.2", "--set", "admittance.damping=10"]
    assert main([*argv, "--out", str(tmp_path / "a")]) in (0, 1)
    assert "only the start value" in capsys.readouterr().err
    assert main([*argv, "--set", "estimator.name=constant", "--out", str(tmp_path / "b")]) in (0, 1)
    assert "only the start value" not in capsys.readouterr().err
