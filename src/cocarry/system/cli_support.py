"""Helpers shared by the ``cocarry demo`` / ``simulate`` / ``run`` / ``bench`` commands."""

from __future__ import annotations

import sys
from pathlib import Path


def resolve_scenario(text: str):
    """A scenario from a TOML path or a shipped scenario's name."""
    from . import builtin_scenario, load_scenario

    p = Path(text)
    if p.suffix == ".toml" or p.exists():
        return load_scenario(p)
    return builtin_scenario(text)


SET_HELP = ("change a scenario key for this run (dotted, e.g. human.mass=1.2, "
            "admittance.damping=[10,10,20] or predictor.name=cv; the value is TOML, a bare word "
            "a string); repeatable, a later --set of the same key wins")


def add_set_argument(parser, help: str = SET_HELP) -> None:
    """The ``--set KEY=VALUE`` option (repeatable) of ``simulate``/``demo``/``run``/``bench``:
    dotted scenario keys parsed by :func:`~cocarry.system.overrides.parse_assignment`, applied by
    :func:`apply_set`."""
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=help)


def set_overrides(args) -> dict:
    """The ``--set`` options as ``{dotted key: value}`` in the order given (a repeated key keeps
    its last value); a malformed assignment or an unknown key is a
    :class:`~cocarry.errors.CocarryError` naming it."""
    from .overrides import parse_assignment

    return dict(parse_assignment(a) for a in (getattr(args, "set", None) or ()))


def apply_set(scen, args):
    """``scen`` with the ``--set`` options applied and validated again (the scenario is unchanged
    without them). The copy keeps the scenario's ``name`` (and so the default run folder
    ``runs/<name>``) unless ``--set name=...`` is given; the run folder records the overrides
    in its ``run.json`` (:func:`record_overrides`)."""
    ov = set_overrides(args)
    if not ov:
        return scen
    from .overrides import apply_overrides

    out = apply_overrides(scen, ov, source=f"{scen.source} with --set")
    for line in set_notes(out, ov):
        print(f"note: {line}", file=sys.stderr)
    return out


def set_notes(scen, overrides: dict) -> list[str]:
    """Lines on ``--set`` keys that the run will (mostly) not use: the admittance's damping (or
    stiffness, mass) is only the start value when an estimator hands its estimate over."""
    est = scen["estimator"]
    if est["name"] == "constant":
        return []
    used = {"damping": True, "stiffness": bool(est.get("use_stiffness")),
            "mass": bool(est.get("use_mass"))}
    return [f"--set admittance.{k}: only the start value; the estimator '{est['name']}' sets "
            f"the admittance's {k} from its first estimate on (set estimator.name=constant to "
            f"keep it)" for k, on in used.items() if on and f"admittance.{k}" in overrides]


def record_overrides(folder, args) -> dict:
    """Record the ``--set`` options in ``folder``'s ``run.json`` as ``"overrides": {dotted key:
    value}`` (``{}`` without any); ``folder`` may be ``None`` (no run folder). Returns them."""
    ov = set_overrides(args)
    if folder is not None:
        folder.info["overrides"] = ov
    return ov


def with_recording(scen, args):
    """``scen`` with the ``--recording/--format/--rate/--trim/--scale`` options of ``cocarry
    simulate``
    as its ``[trajectory]`` (the recording replaces the preset or waypoints; a relative file is
    relative to the current folder). Unchanged without ``--recording``; the other options
    without it are an error."""
    from ..errors import CocarryError

    extra = {k: getattr(args, k, None) for k in ("format", "rate", "trim", "scale")}
    if getattr(args, "recording", None) is None:
        given = [f"--{k}" for k, v in extra.items() if v is not None]
        if given:
            raise CocarryError(f"{', '.join(given)} need --recording FILE")
        return scen
    raw = scen.to_dict()
    tr = {k: raw["trajectory"][k] for k in ("start_delay", "settle", "smoothing")}
    tr["recording"] = str(Path(args.recording).expanduser().resolve())
    tr.update({k: (list(v) if k == "trim" else v) for k, v in extra.items() if v is not None})
    raw["trajectory"] = tr
    raw["duration"] = 0.0        # the recording's own length + settle
    from .scenario import scenario_from_dict

    return scenario_from_dict(raw, source=f"{scen.source} with --recording {args.recording}")


def progress_bar(desc: str, enabled: bool = True):
    """A ``progress(fraction)`` callback drawing a tqdm bar on stderr, and a closer."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=100, desc=desc, unit="%", file=sys.stderr, leave=False,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")
    state = {"n": 0}

    def cb(frac: float) -> None:
        n = int(round(100 * min(max(frac, 0.0), 1.0)))
        if n > state["n"]:
            bar.update(n - state["n"])
            state["n"] = n

    return cb, bar.close


def summary_lines(result, out) -> list[str]:
    """The short summary printed after a run."""
    m = result.metrics
    sc = result.scenario
    tank = m["min_energy_tank"]
    lines = [
        f"{sc.name}: {m['simulated_time']:.1f} s simulated at {1 / sc.dt:.0f} Hz in "
        f"{m['wall_time']:.1f} s (real-time factor {m['realtime_factor']:.1f})",
        f"  stable: {m['stable']}" + (f"  (fault: {m['fault']})" if m["fault"] else ""),
        f"  human force on the object: rms {m['rms_interaction_force']:.2f} N, "
        f"peak {m['peak_interaction_force']:.2f} N",
        f"  tracking error (intended vs actual hand): rms {1000 * m['rms_tracking_error']:.1f} "
        f"mm, peak {1000 * m['peak_tracking_error']:.1f} mm",
        f"  max TCP speed {m['max_tcp_speed']:.3f} m/s (limit {m['tcp_speed_limit']:g} m/s, "
        f"{'within' if m['tcp_speed_within_limit'] else 'ABOVE'})",
        "  energy tank min "
        + ("off" if tank is None else f"{tank:.2f} J")
        + f"; controller step p50 {m['control_step_us_p50']:.0f} µs, "
        f"p99 {m['control_step_us_p99']:.0f} µs",
    ]
    if out is not None:
        lines.append(f"  run folder: {out}")
    return lines
