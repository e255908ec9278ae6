"""The per-axis torque boxes (5) that four motors in the X layout can always deliver, from the
[motors] table (config.Motors): the derivation that examples/crazyflie.toml used to do by
hand in a comment.

The Crazyflie firmware's power distribution in force-torque mode
(src/modules/src/power_distribution_quadrotor.c, bitcraze/crazyflie-firmware at 2a18fc2)
gives motor i the thrust T/4 + s_x,i dT_x + s_y,i dT_y + s_z,i dT_z (signs +-1), with
dT_x = tau_x / (4 a), dT_y = tau_y / (4 a), dT_z = tau_z / (4 k): a = arm_length / sqrt(2) is
each motor's lever about the roll and pitch axes, k = thrust_to_torque the yaw (drag) torque
per newton of thrust. Each motor is then clipped to [0, thrust_max].

At the hover thrust T_h = mass g / 4 per motor, the thrust a motor can gain or lose without
clipping is the headroom min(T_h, thrust_max - T_h). A share `collective_reserve` of it is
kept for the collective (altitude) thrust; the rest, the usable headroom, is split between the
three axes (AXIS_SHARES) so that all three can be at their bound at once with no motor
clipped. The boxes are rounded down to two significant digits (ROUNDED_DIGITS): still within
what the motors deliver, and the same figures whatever the last bits of the constants.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY = 9.81  # m/s^2, the firmware's GRAVITY_MAGNITUDE (src/utils/interface/physicalConstants.h)
X_LEVER = 1.0 / math.sqrt(2.0)  # a / arm_length in the X layout (the firmware: 0.707106781)
# Shares of the usable headroom: roll, pitch, yaw. Roll and pitch alike; yaw, whose torque per
# newton is about 5 times smaller and whose inertia is about twice as large, takes a little
# less than each. 0.3775 / 0.3775 / 0.245 is the split of the hand derivation that
# examples/crazyflie.toml and crazyflie_thrust_upgrade.toml flew with (0.0146 / 0.0146 /
# 0.0093 N of 0.0391 N, and 0.0238 / 0.0238 / 0.0155 N of 0.0638 N, rounded): it gives their
# boxes [1.9e-3, 1.9e-3, 2.6e-4] and [3.1e-3, 3.1e-3, 3.2e-4] N m again.
AXIS_SHARES = (0.3775, 0.3775, 0.245)
ROUNDED_DIGITS = 2
AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class TorqueBoxes:
    """Every intermediate figure of the derivation (SI units), for the report and the checks."""

    lever: float  # m, a: each motor's lever about the roll and pitch axes
    hover_thrust: float  # N per motor, T_h = mass g / 4
    headroom: float  # N per motor, min(T_h, thrust_max - T_h)
    usable: float  # N per motor, (1 - collective_reserve) headroom
    thrust_per_axis: tuple[float, float, float]  # N per motor, dT of each axis at its bound
    torque_per_newton: tuple[float, float, float]  # m: 4 a, 4 a, 4 k (torque per dT)
    exact: tuple[float, float, float]  # N m, what the split delivers, unrounded
    boxes: tuple[float, float, float]  # N m, exact rounded down: the default torque_max


def round_down(value: float, digits: int = ROUNDED_DIGITS) -> float:
    """value > 0 rounded toward zero to `digits` significant digits, as the decimal literal
    (1.9205e-3 -> 1.9e-3, the float that the TOML text "1.9e-3" reads as)."""
    exponent = math.floor(math.log10(value)) - (digits - 1)
    # 1e-9: a value whose decimal form is exactly at a step (2.6e-4 computed as
    # 2.5999999999e-4) is not taken a step lower.
    mantissa = math.floor(value / 10.0**exponent * (1 + 1e-9))
    return float(f"{mantissa}e{exponent}")


def derive(motors) -> TorqueBoxes:
    """The derivation for a config.Motors (layout "x")."""
    lever = X_LEVER * motors.arm_length
    hover = motors.mass * GRAVITY / 4.0
    headroom = min(hover, motors.thrust_max - hover)
    usable = (1.0 - motors.collective_reserve) * headroom
    per_axis = tuple(share * usable for share in AXIS_SHARES)
    per_newton = (4.0 * lever, 4.0 * lever, 4.0 * motors.thrust_to_torque)
    exact = tuple(dt * m for dt, m in zip(per_axis, per_newton))
    return TorqueBoxes(lever, hover, headroom, usable, per_axis, per_newton, exact,
                       tuple(round_down(t) for t in exact))


def report_lines(motors, d: TorqueBoxes, torque_max) -> list[str]:
    """The derivation as `attitude-nmpc design` prints it, ending with the box in use."""
    shares = " / ".join(f"{s:g}" for s in AXIS_SHARES)
    lines = [
        f"Torque boxes from [motors] (layout {motors.layout!r}, "
        "the firmware's force-torque power distribution, design/torque_boxes.py)",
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
