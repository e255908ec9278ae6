"""Test doubles of the backend protocol (attitude_nmpc.backends)."""
from __future__ import annotations

from dataclasses import replace

from attitude_nmpc.backends import Backend


def unavailable(backend: Backend, role: str) -> Backend:
    """The backend with the entry of one role pointing at a module that does not exist."""
    entries = tuple((r, "attitude_nmpc.no_such_module:f" if r == role else e)
                    for r, e in backend.entries)
    return replace(backend, entries=entries)
