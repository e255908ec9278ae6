"""The derivation of the torque boxes from the [motors] table (config.derive_torque_boxes,
whose comment explains it), as `attitude-nmpc design` prints it."""
from __future__ import annotations

from attitude_nmpc.config import AXIS_SHARES, GRAVITY, ROUNDED_DIGITS, Motors, TorqueBoxes


def report_lines(motors: Motors, d: TorqueBoxes, torque_max) -> list[str]:
    """The derivation as `attitude-nmpc design` prints it, ending with the box in use."""
    shares = " / ".join(f"{s:g}" for s in AXIS_SHARES)
    lines = [
        f"Torque boxes from [motors] (layout {motors.layout!r}, "
        "the firmware's force-torque power distribution, config.derive_torque_boxes)",
        f"  lever a = arm_length / sqrt(2) = {motors.arm_length:g} / sqrt(2) = {d.lever:.5g} m",
        f"  hover thrust T_h = mass g / 4 = {motors.mass:g} * {GRAVITY:g} / 4 = "
        f"{d.hover_thrust:.5g} N per motor (thrust_max {motors.thrust_max:g} N)",
        f"  headroom min(T_h, thrust_max - T_h) = {d.headroom:.5g} N; "
        f"{1 - motors.collective_reserve:g} of it usable "
        f"(collective_reserve {motors.collective_reserve:g}): {d.usable:.5g} N",
        f"  split roll / pitch / yaw {shares}: dT = "
        + " / ".join(f"{t:.5g}" for t in d.thrust_per_axis) + " N",
        "  torque per newton 4 a, 4 a, 4 thrust_to_torque = "
        + " / ".join(f"{m:.5g}" for m in d.torque_per_newton) + " m",
        "  deliverable 4 a dT, 4 a dT, 4 k dT = "
        + " / ".join(f"{t:.5g}" for t in d.exact) + " N m",
        f"  rounded down to {ROUNDED_DIGITS} significant digits: "
        + " / ".join(f"{t:g}" for t in d.boxes) + " N m",
        "  torque_max in use: " + " / ".join(f"{t:g}" for t in torque_max) + " N m"
        + ("" if tuple(torque_max) == d.boxes else " (constraints.torque_max, within them)"),
    ]
    return lines
