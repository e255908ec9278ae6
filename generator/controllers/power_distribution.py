"""The Crazyflie firmware's quadrotor power distribution, reimplemented: from a controller's
output to the four motor commands (bitcraze/crazyflie-firmware at 2a18fc2,
src/modules/src/power_distribution_quadrotor.c; the firmware's own tests of it,
test_python/test_power_distribution.py, are checked in tests/unit/test_power_distribution.py).
It is the firmware's, shared by its controllers (pid.py) and by the motor-level plant
(simulation/motor_plant.py), which also takes the collective thrust that holds the altitude
(collective_thrust) from here.

Motors M1..M4 (indices 0..3) sit front right, back right, back left, front left in the body
axes x forward, y left, z up, at +-a on both axes (a = arm_length / sqrt(2), the X layout);
M1 and M3 spin so that their drag torque is -k F about z, M2 and M4 +k F (k =
thrust_to_torque). The motor command is in the firmware's units, 0..UINT16_MAX for 0..thrust_max.

Two modes:
  * force-torque (the NMPC's torques): F_i = T/4 +- tau_x/(4a) +- tau_y/(4a) +- tau_z/(4k),
    negative forces set to 0, then F_i / thrust_max * UINT16_MAX, truncated to an integer;
  * legacy (the firmware's PID): m_i = thrust +- roll/2 +- pitch/2 +- yaw in the firmware's
    units, with roll/2 and pitch/2 truncated to int16 and the legacy pitch sign (a positive
    legacy pitch raises the front motors: nose up, a negative theta here).
Both then go through the capping rule (powerDistributionCap): if the largest command exceeds
UINT16_MAX, every motor is lowered by the excess (the torque kept, the collective thrust given
up), and what is below the idle thrust (0) is raised to it.

Between the two the firmware compensates the battery voltage (motorsCompensateBatteryVoltage,
a thrust-to-PWM inversion). The simulated motors take the command as a thrust,
command / UINT16_MAX * thrust_max: the compensation is taken as exact, and the cap acts on
thrust units instead of on the PWM after the compensation.
"""
from __future__ import annotations

import math

from attitude_nmpc.config import GRAVITY

UINT16_MAX = 65535
INT16_MAX = 32767
IDLE_THRUST = 0  # powerDistributionGetIdleThrust() without arming's idle thrust
# Signs of each motor's share of (roll, pitch, yaw) in force-torque mode, M1..M4.
FORCE_TORQUE_SIGNS = ((-1, -1, -1), (-1, 1, 1), (1, 1, -1), (1, -1, 1))
# The same in legacy mode (roll / 2, pitch / 2, yaw): pitch and yaw have the other sign.
LEGACY_SIGNS = ((-1, 1, 1), (-1, -1, -1), (1, -1, 1), (1, 1, -1))


def _c_int(value: float) -> int:
    """A C float -> integer conversion: toward zero."""
    return int(math.trunc(value))


def force_torque(thrust: float, torque, lever: float, thrust_to_torque: float,
                 thrust_max: float) -> list[int]:
    """Uncapped commands (int32, may exceed UINT16_MAX) for a collective thrust (N) and body
    torques (N m)."""
    parts = (0.25 / lever * torque[0], 0.25 / lever * torque[1],
             0.25 * torque[2] / thrust_to_torque)
    share = 0.25 * thrust
    commands = []
    for signs in FORCE_TORQUE_SIGNS:
        force = share + sum(s * p for s, p in zip(signs, parts))
        commands.append(_c_int(max(force, 0.0) / thrust_max * UINT16_MAX))
    return commands


def legacy(thrust: float, roll: int, pitch: int, yaw: int) -> list[int]:
    """Uncapped commands (int32, may be negative) for the legacy output: thrust in the
    firmware's units, roll, pitch, yaw int16 (the rate PID's outputs, yaw already negated as
    controller_pid.c does)."""
    half_roll, half_pitch = _c_int(roll / 2.0), _c_int(pitch / 2.0)
    return [_c_int(thrust + r * half_roll + p * half_pitch + y * yaw)
            for r, p, y in LEGACY_SIGNS]


def cap(commands) -> tuple[list[int], bool]:
    """The capping rule: the motor commands (0..UINT16_MAX) and whether the top was cut."""
    reduction = max(max(commands) - UINT16_MAX, 0)
    return [max(c - reduction, IDLE_THRUST) for c in commands], reduction > 0


def body_torque(forces, lever: float, thrust_to_torque: float) -> tuple[float, float, float]:
    """N m about x, y, z of the four motor thrusts (N), M1..M4: the inverse of force-torque
    mode for forces it did not clip."""
    f1, f2, f3, f4 = forces
    return (lever * (-f1 - f2 + f3 + f4), lever * (-f1 + f2 + f3 - f4),
            thrust_to_torque * (-f1 + f2 - f3 + f4))


def collective_thrust(phi: float, theta: float, mass: float) -> float:
    """N, all four motors together: the thrust whose vertical part carries the weight mass g
    at the attitude phi, theta (the altitude held)."""
    return mass * GRAVITY / (math.cos(phi) * math.cos(theta))


def legacy_torque_per_unit(lever: float, thrust_to_torque: float, thrust_max: float):
    """N m per unit of the legacy roll, pitch and yaw outputs (pitch in the legacy sign, yaw
    before controller_pid.c negates it), away from clipping: each motor moves by roll / 2,
    pitch / 2 and yaw units of thrust_max / UINT16_MAX."""
    newton = thrust_max / UINT16_MAX
    return (4 * lever * 0.5 * newton, -4 * lever * 0.5 * newton, 4 * thrust_to_torque * newton)
