"""The data dictionary of a run's signals: every column of ``signals.csv`` with its unit, frame,
source and meaning, from the one declaration :data:`cocarry.core.log.SIGNALS`.

:func:`signal_schema` is the dictionary as JSON (written beside every ``signals.csv`` as
``signals.schema.json``), :func:`signals_markdown` the table of docs/api.md (a test keeps the
two equal), :func:`signal_columns` the ``{column: (n,) array}`` of a log, the one place the
log's entries become columns (CSV, :meth:`RunResult.to_dataframe`).
"""

from __future__ import annotations

import numpy as np

from ..core.log import SIGNALS, SOURCES, TIME

__all__ = ["csv_header", "signal_columns", "signal_schema", "signals_markdown"]


def _entries():
    yield "t", TIME
    yield from SIGNALS.items()


def csv_header() -> list[str]:
    """The columns of a simulated run's ``signals.csv``, in order (``t`` first)."""
    return [c for _, s in _entries() for c in s.columns]


def signal_columns(log: dict) -> dict[str, np.ndarray]:
    """``{column: (n,) float64}`` of a run's log (entries of :data:`~cocarry.core.log.SIGNALS`
    plus ``t``), in ``signals.csv``'s order; entries missing from ``log`` are skipped."""
    out = {}
    for name, s in _entries():
        if name not in log:
            continue
        a = np.asarray(log[name], dtype=float).reshape(len(log[name]), -1)
        for j, col in enumerate(s.columns):
            out[col] = a[:, j]
    return out


def signal_schema() -> dict:
    """The data dictionary as JSON: ``{"sources": {...}, "columns": {column: {"signal", "unit",
    "frame", "source", "meaning"}}}`` (``signal``: the key in ``signals.npz`` and
    ``RunResult.log``)."""
    cols = {}
    for name, s in _entries():
        for col in s.columns:
            cols[col] = {"signal": name, "unit": s.unit, "frame": s.frame, "source": s.source,
                         "meaning": s.meaning}
    return {"sources": dict(SOURCES), "columns": cols}


def signals_markdown() -> str:
    """The data dictionary as a Markdown table (one row per signal), what docs/api.md shows."""
    lines = ["| signal (npz / log key) | CSV columns | unit | frame | source | meaning |",
             "|---|---|---|---|---|---|"]
    for name, s in _entries():
        cols = ", ".join(f"`{c}`" for c in s.columns)
        lines.append(f"| `{name}` | {cols} | {s.unit} | {s.frame} | {s.source} | {s.meaning} |")
    lines += ["", "Sources:", ""]
    lines += [f"* `{k}`: {v}" for k, v in SOURCES.items()]
    return "\n".join(lines)
