"""Scenarios shipped with the project (``scenarios/*.toml`` in the repository).

``builtin_scenario("thesis-ch6")`` loads ``scenarios/thesis_ch6.toml`` (names use dashes, files
underscores). The thesis' chapter-6 test is also kept here as :data:`THESIS_CH6`, so
``cocarry demo`` works from an installed (non-editable) package; a test checks that it equals
the TOML file.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import CocarryError
from .scenario import Scenario, load_scenario, scenario_from_dict

__all__ = ["THESIS_CH6", "builtin_names", "builtin_scenario", "scenarios_dir"]

THESIS_CH6: dict = {
    "name": "thesis-ch6",
    "description": "thesis ch. 6: mjt1, ARX (prediction length 50), variable damping, "
                   "1 m / 3 kg bar",
    "seed": 0,
    "trajectory": {"preset": "mjt1", "start_delay": 0.5, "settle": 1.5},
    "human": {"mass": 2.0, "damping": 40.0, "stiffness": 400.0},
    "object": {"kind": "bar", "length": 1.0, "mass": 3.0, "compensate": True},
    "sensor": {"noise": True, "filter_cutoff": 20.0},
    "predictor": {"name": "arx-thesis", "horizon": 50, "gain": 0.3, "max_lead": 0.02,
                  "leak": 2.0, "settings": {"stagger": True}},
    "estimator": {"name": "variable-damping", "use_stiffness": False,
                  "settings": {"mass": 3.0, "b_c": 0.0, "p_max": 0.02, "p_min": -0.02}},
    "admittance": {"mass": 3.0, "damping": 30.0, "stiffness": 15.0},
    "limits": {"max_tcp_speed": 0.5},
}


def scenarios_dir() -> Path | None:
    """The repository's ``scenarios/`` folder, or ``None`` when not available."""
    p = Path(__file__).resolve().parents[3] / "scenarios"
    return p if p.is_dir() else None


def builtin_names() -> list[str]:
    """Names of the shipped scenarios."""
    d = scenarios_dir()
    names = {THESIS_CH6["name"]}
    if d is not None:
        names |= {p.stem.replace("_", "-") for p in d.glob("*.toml")}
    return sorted(names)


def builtin_scenario(name: str) -> Scenario:
    """A shipped scenario by name (``thesis-ch6``, ``push-and-stop``, ...)."""
    d = scenarios_dir()
    if d is not None:
        p = d / f"{name.replace('-', '_')}.toml"
        if p.exists():
            return load_scenario(p)
    if name == THESIS_CH6["name"]:
        return scenario_from_dict(THESIS_CH6, source="builtin:thesis-ch6")
    raise CocarryError(f"unknown scenario {name!r}; shipped: {', '.join(builtin_names())}")
