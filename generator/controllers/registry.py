"""Controllers by their CLI name, imported only when asked for.

Each entry maps a name to "module:factory". The factory is called as factory(config,
**options) and returns an object of the Controller protocol (base.py). A new controller adds
one line to CONTROLLERS. Options the user did not give are not passed, and an option the
factory does not declare is refused with a clear message (e.g. --precision for python-ipopt).
"""
from __future__ import annotations

import inspect

from attitude_nmpc import backends, entry_points
from attitude_nmpc.config import Config
from attitude_nmpc.controllers.base import Controller

CONTROLLERS = {
    "python-ipopt": "attitude_nmpc.controllers.python_ipopt:make",
    "python-rti": "attitude_nmpc.controllers.python_rti:make",
    # the generated C of each backend: c-rti, c-ipopt
    **{f"c-{name}": dict(b.entries)["controller"] for name, b in backends.BACKENDS.items()},
    "ctc": "attitude_nmpc.controllers.ctc:make",
    # the Crazyflie firmware's PID, in its 1 kHz loop (the motor-level plant only)
    "pid": "attitude_nmpc.controllers.pid:make",
}


class ControllerUnavailable(RuntimeError):
    """The controller cannot be created: not installed yet, or an option it does not take."""


def controller_names() -> tuple[str, ...]:
    return tuple(CONTROLLERS)


def _factory(name: str):
    if name not in CONTROLLERS:
        raise ControllerUnavailable(f"unknown controller {name!r}; choose one of "
                                    f"{', '.join(CONTROLLERS)}")
    try:
        return entry_points.load(CONTROLLERS[name], f"controller {name!r}")
    except entry_points.Unavailable as exc:
        raise ControllerUnavailable(str(exc)) from None


def make_controller(name: str, config: Config, **options) -> Controller:
    """Create the controller called `name` (see CONTROLLERS) for a configuration."""
    factory = _factory(name)
    parameters = inspect.signature(factory).parameters.values()
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)
    accepted = {p.name for p in parameters if p.kind in (inspect.Parameter.KEYWORD_ONLY,
                                                         inspect.Parameter.POSITIONAL_OR_KEYWORD)}
    refused = sorted(set(options) - accepted) if not takes_any else []
    if refused:
        raise ControllerUnavailable(f"controller {name!r} does not take the option(s) "
                                    f"{', '.join(refused)}")
    from attitude_nmpc.problem.ocp import DisturbanceUnsupported  # CasADi: only when asked for
    try:
        return factory(config, **options)
    except DisturbanceUnsupported as exc:
        raise ControllerUnavailable(str(exc)) from None
