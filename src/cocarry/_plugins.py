"""Finding a user's predictor / estimator factory by name: registered in this process, written
as ``module:attribute`` (a scenario can name a class in any importable module), or declared by
an installed package under an entry-point group (``cocarry.predictors``, ``cocarry.estimators``).
"""

from __future__ import annotations

import importlib
from importlib import metadata

from .errors import CocarryError

__all__ = ["check_object_dt", "entry_point_names", "find_factory", "registration_key"]


def entry_point_names(group: str) -> tuple[str, ...]:
    """The names installed packages declare under the entry-point ``group``."""
    return tuple(ep.name for ep in metadata.entry_points(group=group))


def find_factory(name: str, registered: dict, group: str, what: str):
    """The factory of ``name``: ``registered[name]``, the attribute of ``module:attribute``
    (imported), or the entry point ``name`` of ``group``; ``None`` if ``name`` is none of
    these. Import failures are :class:`CocarryError` naming ``what`` and the name."""
    if name in registered:
        return registered[name]
    if ":" in name:
        mod, _, attr = name.partition(":")
        try:
            obj = importlib.import_module(mod)
        except ImportError as exc:
            raise CocarryError(f"{what} {name!r}: cannot import module {mod!r} ({exc}); is it "
                               "on the Python path?") from None
        for part in attr.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                raise CocarryError(f"{what} {name!r}: module {mod!r} has no {attr!r}") from None
        return obj
    for ep in metadata.entry_points(group=group):
        if ep.name == name:
            try:
                return ep.load()
            except Exception as exc:    # noqa: BLE001 - any import error of the plug-in
                raise CocarryError(f"{what} {name!r}: the entry point {ep.value!r} of group "
                                   f"{group!r} failed to load ({type(exc).__name__}: "
                                   f"{exc})") from None
    return None


def registration_key(kind: str, name, factory, builtin) -> str:
    """The key under which ``register_<kind>(name, factory)`` stores ``factory``: ``name`` as
    given; a built-in name (in ``builtin``), an empty name or a non-callable factory is a
    :class:`CocarryError`."""
    key = str(name)
    if key in builtin:
        raise CocarryError(f"register_{kind}: {name!r} is a built-in {kind} name")
    if not key or not callable(factory):
        raise CocarryError(f"register_{kind}: expected a name and a callable factory, got "
                           f"{name!r}, {factory!r}")
    return key


def check_object_dt(kind: str, obj, dt: float) -> None:
    """A user's ``kind`` object (predictor, estimator) that has a ``dt`` must have the loop's."""
    own = getattr(obj, "dt", None)
    if isinstance(own, int | float) and abs(float(own) - dt) > 1e-12 * dt:
        raise CocarryError(f"{kind} object {obj!r}: its dt {own} s differs from the "
                           f"loop's {dt} s")
