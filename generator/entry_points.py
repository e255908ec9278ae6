"""Lazy "module:function" look-ups: controllers and backends are imported only when used, so
that a missing optional part (cffi build, Ipopt) is one clear error, not an import failure."""
from __future__ import annotations

import importlib


class Unavailable(RuntimeError):
    """The module or the function behind an entry cannot be loaded; the message says why."""


def load(entry: str, subject: str):
    """The function behind "module:function"; Unavailable names `subject` and what is missing."""
    module_name, _, attribute = entry.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name or module_name.startswith(f"{exc.name}."):
            raise Unavailable(f"{subject} is not available: its module {module_name} is not "
                              "part of this installation") from None
        raise Unavailable(f"{subject} is not available: it needs the module {exc.name!r}, "
                          "which is not installed") from None
    try:
        return getattr(module, attribute)
    except AttributeError:
        raise Unavailable(f"{subject} is not available: {module_name} has no function "
                          f"{attribute!r}") from None
