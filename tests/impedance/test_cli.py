"""``cocarry human`` + ``cocarry estimate`` end to end."""

import json

import pytest

from cocarry.cli import main


def _human(out, kind):
    # a probe the estimators are not told about: 3 mm, 12-18 Hz
    rc = main(["human", "--out", str(out), "--mass", "0.8", "--damping", "30",
               "--stiffness", "1000", "--duration", "6", "--probe-amplitude", "0.003",
               "--probe-band", "12,18", "--probe-kind", kind])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def human_run(tmp_path_factory):
    return _human(tmp_path_factory.mktemp("human"), "multisine")


@pytest.fixture(scope="module")
def human_chirp(tmp_path_factory):
    return _human(tmp_path_factory.mktemp("chirp"), "chirp")


@pytest.mark.parametrize("method, data", [("online", "human_run"), ("iefd", "human_run"),
                                          ("online", "human_chirp")])
def test_estimate_finds_the_truth_without_being_told_the_band(request, method, data):
    human_run = request.getfixturevalue(data)
    js = human_run / f"{method}.json"
    png = human_run / f"{method}.png"
    rc = main(["estimate", "--input", str(human_run / "human.csv"), "--method", method,
               "--json", str(js), "--plot", str(png)])
    assert rc == 0 and png.stat().st_size > 1000
    res = json.loads(js.read_text())
    truth = json.loads((human_run / "truth.json").read_text())["truth_start"]
    assert res["method"] == method
    for j, ax in enumerate("xyz"):
        d = res["axes"][ax]
        assert d["damping"] == pytest.approx(truth["damping"][j], rel=0.10)
        assert d["mass"] == pytest.approx(truth["mass"][j], rel=0.10)
        assert d["stiffness"] == pytest.approx(truth["stiffness"][j], rel=0.25)
        if method == "online":
            assert d["stiffness_std"] > 0


def test_estimate_json_nulls_and_errors(human_run, capsys):
    js = human_run / "bayes.json"
    assert main(["estimate", "--input", str(human_run / "human.csv"), "--method", "bayes",
                 "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    d = res["axes"]["x"]
    assert d["mass"] is None and d["damping"] is None and d["stiffness_std"] > 0
    # Δf/Δx on a moving human with mass and damping is not K: the CLI must not hand out a
    # confident interval with an empty warning list
    truth = json.loads((human_run / "truth.json").read_text())["truth_start"]
    for ax in "xyz":
        k, s = res["axes"][ax]["stiffness"], res["axes"][ax]["stiffness_std"]
        assert abs(k - truth["stiffness"]["xyz".index(ax)]) > 3 * s
        assert any(w.startswith(f"axis {ax}: bayes stiffness") for w in res["warnings"])
    assert "not credible" in capsys.readouterr().out
    js = human_run / "vd.json"
    assert main(["estimate", "--input", str(human_run / "human.csv"), "--method",
                 "variable-damping", "--json", str(js)]) == 0
    assert json.loads(js.read_text())["damping_lower_bound"] == [-20.0] * 3
    bad = human_run / "bad.csv"
    bad.write_text("t,x,y,z\n0,0,0,0\n0.002,0,0,0\n")
    assert main(["estimate", "--input", str(bad), "--method", "online",
                 "--json", str(human_run / "x.json")]) == 2
    assert "force" in capsys.readouterr().err
