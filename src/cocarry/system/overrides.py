"""Dotted scenario keys: change a scenario with ``{"human.mass": 1.2, "seed": 3}``.

The one way a study, a tuner or ``cocarry simulate --set`` changes a scenario. A key is a
top-level key (``seed``, ``duration``, ``name``, ``description``, ``dt``), ``table.key`` of
:data:`~cocarry.system.scenario.SCHEMA` (``human.stiffness``; a per-axis vector key takes one
number for all three axes or a list of three), or ``table.key.sub`` below a settings table
(``predictor.settings.window``). The changed scenario is validated again by
:func:`~cocarry.system.scenario.scenario_from_dict`, so a bad value fails with the same message
as in a TOML file; an unknown key fails naming it. A new component name (``predictor.name``,
``estimator.name``) resets that table's ``settings``, as :meth:`Scenario.replace` does (the old
component's settings rarely fit the new one: ``predictor.name=cv`` on the ARX's ``stagger``);
``predictor.settings.KEY`` overrides given with it are the new settings.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Mapping
from typing import Any

from ..errors import CocarryError
from .scenario import _COMPONENTS, SCHEMA, TOP, Scenario, scenario_from_dict

__all__ = ["apply_overrides", "check_key", "parse_assignment", "scenario_toml"]


def check_key(key: str, where: str = "") -> tuple[str, ...]:
    """The parts of a dotted scenario key, or a :class:`CocarryError` naming it (``where``
    says where it was written, e.g. ``"study.toml: [vary]"``)."""
    pre = f"{where}: " if where else ""
    if not isinstance(key, str) or not key:
        raise CocarryError(f"{pre}expected a dotted scenario key such as 'human.mass', "
                           f"got {key!r}")
    parts = tuple(key.split("."))
    if len(parts) == 1:
        if parts[0] in TOP:
            return parts
        if parts[0] in SCHEMA:
            raise CocarryError(f"{pre}{key!r} is a table; name one of its keys, e.g. "
                               f"'{key}.{next(iter(SCHEMA[key]))}'")
        raise CocarryError(f"{pre}unknown scenario key {key!r} (top-level keys: "
                           f"{', '.join(TOP)}; tables: {', '.join(SCHEMA)})")
    table, name = parts[0], parts[1]
    if table not in SCHEMA:
        raise CocarryError(f"{pre}unknown scenario key {key!r}: no table [{table}] "
                           f"(tables: {', '.join(SCHEMA)})")
    if name not in SCHEMA[table]:
        raise CocarryError(f"{pre}unknown scenario key {key!r}: [{table}] has no key {name!r} "
                           f"(allowed: {', '.join(SCHEMA[table])})")
    if len(parts) > 2 and SCHEMA[table][name].kind != "table":
        raise CocarryError(f"{pre}unknown scenario key {key!r}: {table}.{name} is not a table "
                           "of settings")
    if any(p == "" for p in parts):
        raise CocarryError(f"{pre}malformed scenario key {key!r}")
    return parts


def apply_overrides(scen: Scenario, overrides: Mapping[str, Any], *, source: str | None = None,
                    check_components: bool = True) -> Scenario:
    """A copy of ``scen`` with the dotted keys of ``overrides`` set, validated again.

    Keys are applied in order (a later key wins); ``source`` names the result in error
    messages (default: the scenario's own source)."""
    raw = scen.to_dict()
    for table in _COMPONENTS:
        new = overrides.get(f"{table}.name")
        if new is not None and new != raw.get(table, {}).get("name"):
            raw.setdefault(table, {})["settings"] = {}
    for key, value in overrides.items():
        parts = check_key(key, source or scen.source)
        if len(parts) == 1:
            raw[parts[0]] = copy.deepcopy(value)
            continue
        node = raw.setdefault(parts[0], {})
        for p in parts[1:-1]:
            nxt = node.get(p)
            if not isinstance(nxt, dict):
                nxt = {}
                node[p] = nxt
            node = nxt
        node[parts[-1]] = copy.deepcopy(value)
    return scenario_from_dict(raw, source=source or scen.source,
                              check_components=check_components)


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"table.key=value"`` -> ``(key, value)``; the value is read as a TOML value
    (``1.2``, ``[1, 2, 3]``, ``true``, ``"arx"``), a bare word as a string
    (``predictor.name=minjerk``)."""
    if "=" not in text:
        raise CocarryError(f"--set {text!r}: expected KEY=VALUE, e.g. human.mass=1.2")
    key, _, value = text.partition("=")
    key, value = key.strip(), value.strip()
    check_key(key, f"--set {text!r}")
    if value == "":
        raise CocarryError(f"--set {text!r}: empty value")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        if any(c in value for c in "[]{}\"'=,"):
            raise CocarryError(f"--set {text!r}: {value!r} is not a valid TOML value") from None
        parsed = value
    if isinstance(parsed, float) and parsed != parsed:
        raise CocarryError(f"--set {text!r}: NaN is not a valid value")
    return key, parsed


def _toml_value(v, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise CocarryError(f"{where}: cannot write the non-finite value {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)            # a JSON string is a valid TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x, where) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x, where)}"
                                for k, x in v.items()) + " }"
    raise CocarryError(f"{where}: cannot write {type(v).__name__} to TOML")


def scenario_toml(scen: Scenario, header: str = "") -> str:
    """The scenario as a TOML file that :func:`~cocarry.system.scenario.load_scenario` reads
    back to the same scenario (``header`` lines become comments)."""
    d = scen.to_dict()
    lines = [f"# {h}" if h else "#" for h in header.splitlines()]
    for k in TOP:
        if k in d:
            lines.append(f"{k} = {_toml_value(d[k], k)}")
    for table in SCHEMA:
        vals = d.get(table, {})
        plain = {k: v for k, v in vals.items()
                 if not isinstance(v, dict) and not (isinstance(v, list) and v
                                                     and isinstance(v[0], dict))}
        lines += ["", f"[{table}]"]
        lines += [f"{k} = {_toml_value(v, f'{table}.{k}')}" for k, v in plain.items()]
        for k, v in vals.items():
            if isinstance(v, dict):
                lines += ["", f"[{table}.{k}]"]
                lines += [f"{json.dumps(sk)} = {_toml_value(sv, f'{table}.{k}.{sk}')}"
                          for sk, sv in v.items()]
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    lines += ["", f"[[{table}.{k}]]"]
                    lines += [f"{ik} = {_toml_value(iv, f'{table}.{k}')}"
                              for ik, iv in item.items()]
    return "\n".join(lines) + "\n"
