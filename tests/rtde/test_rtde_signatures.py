"""The fake RTDE interfaces have the real ur_rtde signatures (compared when ur-rtde is installed).

ur_rtde is a pybind11 extension: ``inspect.signature`` does not work on it, so the signature is
read from the first line of each method's docstring, which pybind11 generates as
``name(self: Cls, p: type = default, ...) -> ret``. Parameters pybind11 left unnamed (``arg0``,
``arg1``, ...) can only be passed positionally, so the fake must make them positional-only; named
parameters must have the same name and default.
"""

from __future__ import annotations

import ast
import inspect
import re

import pytest
from fake_rtde import CONTROL_METHODS, RECEIVE_METHODS, FakeRobot, make_modules


def _split_top(text: str) -> list[str]:
    out, depth, cur = [], 0, ""
    for ch in text:
        if ch in "([<{":
            depth += 1
        elif ch in ")]>}":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    if cur.strip():
        out.append(cur.strip())
    return out


def parse_pybind_signature(doc: str):
    """``[(name, default_or_EMPTY), ...]`` without ``self``, from a pybind11 docstring."""
    first = doc.strip().splitlines()[0]
    m = re.match(r"^\w+\((.*)\)\s*->", first)
    assert m, f"unexpected docstring {first!r}"
    params = []
    for part in _split_top(m.group(1))[1:]:  # skip self
        name, _, rest = part.partition(":")
        default = inspect.Parameter.empty
        if "=" in rest:
            text = rest.split("=", 1)[1].strip()
            enum = re.match(r"<[\w.]+: (-?\d+)>", text)
            default = int(enum.group(1)) if enum else ast.literal_eval(text)
        params.append((name.strip(), default))
    return params


def _fake_params(func):
    ps = list(inspect.signature(func).parameters.values())[1:]  # skip self
    return ps


@pytest.fixture(scope="module")
def real_modules():
    control = pytest.importorskip("rtde_control", reason="ur-rtde not installed")
    receive = pytest.importorskip("rtde_receive", reason="ur-rtde not installed")
    return control.RTDEControlInterface, receive.RTDEReceiveInterface


def test_parser_on_a_known_signature():
    doc = ("__init__(self: X, hostname: str, frequency: float = -1.0, flags: int = "
           "<Flags.FLAG_UPLOAD_SCRIPT: 1>, free_axes: list[int] = [1, 1, 1], arg0: list[float]) "
           "-> None")
    assert parse_pybind_signature(doc) == [
        ("hostname", inspect.Parameter.empty), ("frequency", -1.0), ("flags", 1),
        ("free_axes", [1, 1, 1]), ("arg0", inspect.Parameter.empty)]


@pytest.mark.parametrize("which", ["control", "receive"])
def test_fake_signatures_match_installed_ur_rtde(real_modules, which):
    real_cls = real_modules[0] if which == "control" else real_modules[1]
    control, receive = make_modules(FakeRobot())
    fake_cls = control.RTDEControlInterface if which == "control" else \
        receive.RTDEReceiveInterface
    methods = CONTROL_METHODS if which == "control" else RECEIVE_METHODS
    for name in methods:
        real = parse_pybind_signature(getattr(real_cls, name).__doc__)
        fake = _fake_params(getattr(fake_cls, name))
        assert len(fake) == len(real), f"{which}.{name}: {len(fake)} params, real has {len(real)}"
        for (rname, rdefault), fp in zip(real, fake, strict=True):
            if re.fullmatch(r"arg\d+", rname):
                assert fp.kind is inspect.Parameter.POSITIONAL_ONLY, \
                    f"{which}.{name}: {fp.name} must be positional-only (real: {rname})"
            else:
                assert fp.name == rname, f"{which}.{name}: parameter {fp.name} vs real {rname}"
            assert fp.default == rdefault, f"{which}.{name}({rname}): default {fp.default!r} " \
                f"vs real {rdefault!r}"


def test_backend_only_calls_methods_of_the_fake():
    """The fake defines nothing beyond the compared methods, so a backend call to anything else
    fails the fault tests with AttributeError; this checks that list is complete."""
    control, receive = make_modules(FakeRobot())
    public = {n for n in vars(control.RTDEControlInterface) if not n.startswith("_")}
    assert public == set(CONTROL_METHODS) - {"__init__"}
    public = {n for n in vars(receive.RTDEReceiveInterface) if not n.startswith("_")}
    assert public == set(RECEIVE_METHODS) - {"__init__"}
