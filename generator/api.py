"""attitude-nmpc from Python: the pipeline's stages as functions, for notebooks and scripts.

    from attitude_nmpc import api
    config = api.load_config("examples/paper.toml")
    d = api.design(config)                     # Procedure 1 (frozen Design)
    certification = api.certify(config, d)     # every certificate, with margins

Each function takes the previous stage's frozen dataclass and returns its own; the command
line (attitude-nmpc ...) is a thin layer over the same functions.
"""
from __future__ import annotations

from dataclasses import replace

from attitude_nmpc.config import Config, load_config
from attitude_nmpc.design.certificates import Certification, certify as _certify
from attitude_nmpc.design.generation_checks import refusals as _refusals
from attitude_nmpc.design import procedure
from attitude_nmpc.design.procedure import Design
from attitude_nmpc.problem.estimator import design_estimator
from attitude_nmpc.problem.model import build_model

__all__ = ["load_config", "design", "certify", "refusals"]


def design(config: Config) -> Design:
    """Procedure 1 for config and, with a [disturbance] table, the disturbance observer
    designed and certified on the prediction model (Design.estimator)."""
    d = procedure.design(config)
    if config.disturbance is None:
        return d
    return replace(d, estimator=design_estimator(config, d))


def certify(config: Config, d: Design | None = None, **sampling) -> Certification:
    """Every certificate of the design d of config (designed here if None), continuous time
    and sampled data; `sampling` takes `samples` and `seed` of the terminal-set sample."""
    d = design(config) if d is None else d
    return _certify(config, d, build_model(config, d), **sampling)


def refusals(config: Config, d: Design | None = None) -> list[str]:
    """Why `generate` would refuse this design without --force (empty: it is certified)."""
    d = design(config) if d is None else d
    return _refusals(config, d, build_model(config, d))
