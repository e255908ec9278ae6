"""What `generate` refuses without --force: a design whose stability guarantee does not hold.

A configuration that cannot be loaded at all (a horizon or a sample time of 0, say) is a
configuration error (exit 2) and cannot be forced; these are designs that load but that the
paper's argument does not cover.
"""
from __future__ import annotations

from attitude_nmpc.config import Config
from attitude_nmpc.design.certificates import MIN_TERMINAL_FRACTION, certify
from attitude_nmpc.design.procedure import Design


def refusals(config: Config, d: Design, model) -> list[str]:
    """Reasons not to generate the design d of config (empty: it is certified); `model` as
    for certificates.certify."""
    reasons = []
    hover_radius = d.eps([0.0, 0.0, 0.0])
    if hover_radius < MIN_TERMINAL_FRACTION * d.angle_max:
        torque = ("the torque limits" if config.disturbance is None else
                  "the torque left for control torque_max - disturbance.torque_max")
        reasons.append(
            f"impossible limits: the terminal set (33) at the level set point has radius "
            f"{hover_radius:.3g} (eps_max {d.eps_max:.3g} from {torque} (20), "
            f"{d.eps_rate_bound:.3g} from the rate limit), below {MIN_TERMINAL_FRACTION:g} of "
            f"the angle limit {d.angle_max:.3g} rad: no plan can be certified")
    for c in certify(config, d, model).certificates:
        if not c.holds:
            reasons.append(f"certificate {c.name} fails (margin {c.margin:.3g}): "
                           f"{c.description}")
    return reasons
