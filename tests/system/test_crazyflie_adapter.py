"""The Crazyflie app's adapter (examples/crazyflie_app/src/controller_nmpc.c) in closed loop, in
the firmware's units, without the firmware: the adapter and a generated float controller built
for the host against the stubs (NMPC_CF_STUBS), driven tick by tick at 1 kHz as the stabilizer
drives it, the NMPC task's body run after each tick, the firmware's power distribution
(controlModeForceTorque) between it and the rigid body with four lagging motors (the
motor-level plant, generator/simulation/motor_plant.py: each motor's speed a first-order lag of
70 ms, thrust proportional to its square; examples/crazyflie.toml's model takes 72 ms)."""
from __future__ import annotations

import json
import math
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest

from attitude_nmpc import cli
from attitude_nmpc.build import cbuild
from attitude_nmpc.simulation import scenarios
from attitude_nmpc.simulation.motor_plant import MotorOptions, MotorPlant
from attitude_nmpc.simulation.plant import PlantOptions
from attitude_nmpc.target import build as target_build
from attitude_nmpc.config import load_config

from helpers.paths import CRAZYFLIE_TOML, EXAMPLES

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

APP = EXAMPLES / "crazyflie_app"
TICK = 1e-3  # s, the stabilizer loop (RATE_MAIN_LOOP)
THRUST_FULL_SCALE = 65535.0

# The firmware's constants (platform_defaults_cf2.h, CONFIG_CRAZYFLIE_21_PLUS), as in
# examples/crazyflie.toml.
ARM_LENGTH = 0.046  # m
THRUST_MAX = 0.12  # N per motor
THRUST2TORQUE = 0.0069928948992470565  # m
CF_MASS = 0.029  # kg
HOVER_THRUST = CF_MASS * 9.81 / (4 * THRUST_MAX) * THRUST_FULL_SCALE  # setpoint_t's thrust
# s: the motors' true time constant, issue 25's Crazyflie figure (the motor-level plant's
# default), against the 72 ms that the controller's model takes.
MOTOR_TIME_CONSTANT = 0.07

_CDEF = """
typedef uint32_t stabilizerStep_t;
typedef union { struct { float x; float y; float z; }; float axis[3]; } Axis3f;
typedef struct { uint32_t timestamp; float roll; float pitch; float yaw; } attitude_t;
struct vec3_s { uint32_t timestamp; float x; float y; float z; };
typedef struct { union { struct { float q0; float q1; float q2; float q3; };
                         struct { float x; float y; float z; float w; }; }; } quaternion_t;
typedef struct { float pressure; float temperature; float asl; } baro_t;
typedef struct { Axis3f acc; Axis3f gyro; Axis3f mag; baro_t baro;
                 uint64_t interruptTimestamp; } sensorData_t;
typedef struct { attitude_t attitude; quaternion_t attitudeQuaternion; struct vec3_s position;
                 struct vec3_s velocity; struct vec3_s acc; } state_t;
typedef enum { controlModeLegacy = 0, controlModeForceTorque = 1, controlModeForce = 2 }
    control_mode_t;
typedef struct {
    union { struct { int16_t roll; int16_t pitch; int16_t yaw; float thrust; };
            struct { float thrustSi; union { float torque[3];
                                             struct { float torqueX; float torqueY;
                                                      float torqueZ; }; }; };
            float normalizedForces[4]; };
    control_mode_t controlMode; } control_t;
typedef enum { modeDisable = 0, modeAbs, modeVelocity } stab_mode_t;
typedef struct { stab_mode_t x; stab_mode_t y; stab_mode_t z; stab_mode_t roll;
                 stab_mode_t pitch; stab_mode_t yaw; stab_mode_t quat; } setpoint_mode_t;
typedef struct { uint32_t timestamp; attitude_t attitude; attitude_t attitudeRate;
                 quaternion_t attitudeQuaternion; float thrust; struct vec3_s position;
                 struct vec3_s velocity; struct vec3_s acceleration; struct vec3_s jerk;
                 bool velocity_body; setpoint_mode_t mode; } setpoint_t;
void controllerOutOfTreeInit(void);
bool controllerOutOfTreeTest(void);
void controllerOutOfTree(control_t *control, const setpoint_t *setpoint,
                         const sensorData_t *sensors, const state_t *state,
                         const stabilizerStep_t stabilizerStep);
bool controllerNmpcWorkerRun(void);
void environmentSetArmed(bool armed);
void environmentSetMaxThrust(float newtons);
void environmentSetCycles(uint32_t cycles);
void environmentSetStepCycles(uint32_t own, uint32_t other);
void environmentSetPositionOutput(float thrust, float roll, float pitch);
void environmentSetTiltLimits(float roll, float pitch);
float environmentTiltLimit(int axis);
uint32_t environmentPositionResets(void);
uint32_t environmentPidCalls(void);
uint32_t environmentPidResets(void);
float environmentPidYawTarget(void);
void *environmentLogVariable(const char *name);
void *environmentParamVariable(const char *name);
size_t environmentStructSize(int which);
"""


def table_flags(config_name: str, generated) -> list[str]:
    """What src/Kbuild reads from the generated header: NMPC_CF_DISTURBANCE for a
    [disturbance] table, NMPC_CF_LAG for an [actuator] table."""
    header = (generated / f"{config_name}_config.h").read_text()
    return [flag for macro, flag in (("_DISTURBANCE_MAX ", "-DNMPC_CF_DISTURBANCE=1"),
                                     ("_LAG_FACTOR ", "-DNMPC_CF_LAG=1")) if macro in header]


def adapter_flags(config_name: str, generated) -> list[str]:
    """The adapter's compile flags against the stubs (C11, the project's strict warnings),
    with src/Kbuild's flags of the controller's tables."""
    c11 = [flag if flag != "-std=c99" else "-std=c11" for flag in cbuild.STRICT_FLAGS]
    return [*c11, "-DNMPC_CF_STUBS", f"-DNMPC_CONTROLLER={config_name}",
            f"-DNMPC_CONTROLLER_UPPER={config_name.upper()}",
            f'-DNMPC_CONTROLLER_HEADER="{config_name}.h"', f"-I{generated}",
            f"-I{APP / 'stubs'}", f"-I{EXAMPLES / 'firmware'}",
            *table_flags(config_name, generated)]


def generate(config_path, out, name) -> None:
    assert cli.main(["generate", str(config_path), "-o", str(out), "--precision", "float",
                     "--name", name]) == 0


def build_adapter(config_path, work, extra_flags=()):
    """(config, ffi, lib): the adapter, the stand-ins and the controller of config_path,
    generated by the CLI as the app's Makefile does, in one host library."""
    import cffi

    config = load_config(config_path)
    generated = work / "nmpc"
    generate(config_path, generated, config.name)
    cc = cbuild.compiler()
    objects = []
    for source in sorted(generated.glob("*.c")):  # the controller itself: C99
        objects.append(work / f"{source.stem}.o")
        subprocess.run([*cc, *cbuild.STRICT_FLAGS, "-O2", "-fPIC", "-c", str(source), "-o",
                        str(objects[-1])], check=True)
    library = work / "libcrazyflie_app.so"
    subprocess.run([*cc, *adapter_flags(config.name, generated), *extra_flags, "-O2",
                    *cbuild.SHARED, str(APP / "src" / "controller_nmpc.c"),
                    str(APP / "stubs" / "firmware_environment.c"), *map(str, objects),
                    "-o", str(library), "-lm"], check=True)
    ffi = cffi.FFI()
    ffi.cdef(_CDEF)
    lib = ffi.dlopen(str(library))
    sizes = [ffi.sizeof(t) for t in ("setpoint_t", "sensorData_t", "state_t", "control_t")]
    assert sizes == [lib.environmentStructSize(i) for i in range(4)] == [152, 56, 80, 20]
    lib.environmentSetMaxThrust(4 * THRUST_MAX)  # powerDistributionGetMaxThrust()
    return config, ffi, lib


@pytest.fixture(scope="module")
def adapter(tmp_path_factory):
    """The app with examples/crazyflie.toml's controller (build_adapter)."""
    return build_adapter(CRAZYFLIE_TOML, tmp_path_factory.mktemp("crazyflie_adapter"))


def motor_commands(control, legacy=False) -> np.ndarray:
    """The firmware's power distribution (power_distribution_quadrotor.c, M1 front right, M2
    back right, M3 back left, M4 front left), to PWM, capped, back to forces, N.
    controlModeForceTorque: per motor thrust/4 -+ roll -+ pitch -+ yaw parts, the roll and
    pitch parts tau / (4 a) with the lever a = ARM_LENGTH / sqrt(2), the yaw part
    tau_z / (4 THRUST2TORQUE), each motor clipped at 0, converted to PWM (force / THRUST_MAX *
    65535). controlModeLegacy (the PID): PWM thrust -+ roll/2 -+ pitch/2 -+ yaw (int16).
    Then all lowered by the excess of the highest over 65535 (powerDistributionCap), idle
    thrust 0: the four motor commands (0 .. 65535)."""
    if legacy:
        r, p = int(control.roll / 2), int(control.pitch / 2)
        t, y = control.thrust, control.yaw
        pwm = np.trunc(np.maximum(np.array([t - r + p + y, t - r - p - y, t + r - p + y,
                                            t + r + p - y]), 0.0))
    else:
        arm = 0.707106781 * ARM_LENGTH
        roll = 0.25 / arm * control.torqueX
        pitch = 0.25 / arm * control.torqueY
        yaw = 0.25 * control.torqueZ / THRUST2TORQUE
        thrust = 0.25 * control.thrustSi
        forces = np.array([thrust - roll - pitch - yaw, thrust - roll + pitch + yaw,
                           thrust + roll + pitch - yaw, thrust + roll - pitch + yaw])
        pwm = np.trunc(np.maximum(forces, 0.0) / THRUST_MAX * THRUST_FULL_SCALE)
    return np.maximum(pwm - max(pwm.max() - THRUST_FULL_SCALE, 0.0), 0.0)


def motor_forces(control, legacy=False) -> np.ndarray:
    """The motor thrusts the commands ask for (N), the force-torque mode's conversion."""
    return motor_commands(control, legacy) / THRUST_FULL_SCALE * THRUST_MAX


def body_torque(forces: np.ndarray) -> np.ndarray:
    """The torque the four motor forces put on the body (the inverse of the distribution)."""
    arm = 0.707106781 * ARM_LENGTH
    f1, f2, f3, f4 = forces
    return np.array([arm * (-f1 - f2 + f3 + f4), arm * (-f1 + f2 + f3 - f4),
                     THRUST2TORQUE * (-f1 + f2 - f3 + f4)])


class GyroLowPass:
    """The firmware's gyro filter (the sensors task: a second-order Butterworth low-pass at
    80 Hz on the 1 kHz samples, GYRO_LPF_CUTOFF_FREQ), by the bilinear transform, per axis."""

    def __init__(self, cutoff=80.0, rate=1000.0):
        w = math.tan(math.pi * cutoff / rate)
        c = 1.0 + math.sqrt(2.0) * w + w * w
        self.b = np.array([w * w, 2 * w * w, w * w]) / c
        self.a = np.array([2.0 * (w * w - 1.0), 1.0 - math.sqrt(2.0) * w + w * w]) / c
        self.delay = None  # per axis: the last two internal values

    def __call__(self, sample: np.ndarray) -> np.ndarray:
        if self.delay is None:  # started at rest at the first sample (its DC gain is 1)
            self.delay = np.stack([sample, sample]) / self.b.sum() * (1 + self.a.sum())
        d0 = sample - self.a[0] * self.delay[0] - self.a[1] * self.delay[1]
        out = self.b[0] * d0 + self.b[1] * self.delay[0] + self.b[2] * self.delay[1]
        self.delay = np.stack([d0, self.delay[0]])
        return out


class FirmwareLoop:
    """The stabilizer's view of the plant: state_t, sensorData_t and setpoint_t filled as the
    firmware fills them (degrees, the legacy pitch sign, the gyro in deg/s through the sensors
    task's 80 Hz low-pass), one call of the out-of-tree controller per 1 kHz tick into the
    stabilizer's one control_t (which keeps what a controller leaves alone), its motor commands
    held over the tick by the motors (MotorPlant.advance_tick: each motor's speed lags its
    command by motor_time_constant), the NMPC task's body after it."""

    def __init__(self, adapter, gyro_filter=True, motor_time_constant=MOTOR_TIME_CONSTANT):
        self.config, self.ffi, self.lib = adapter
        ffi = self.ffi
        self.control = ffi.new("control_t *")
        self.setpoint = ffi.new("setpoint_t *")
        self.sensors = ffi.new("sensorData_t *")
        self.state = ffi.new("state_t *")
        # [eta, omega], rad, rad/s, right-handed, and the motors (at the hover thrust)
        self.motors = MotorPlant(self.config, PlantOptions(), MotorOptions(motor_time_constant))
        self.gyro_vibration = lambda tick: (0.0, 0.0, 0.0)  # deg/s added to the gyro
        self.gyro_filter = GyroLowPass() if gyro_filter else (lambda gyro: gyro)
        self.tick = 1  # the stabilizer starts counting at 1
        self.setpoint.mode.roll = self.setpoint.mode.pitch = self.setpoint.mode.yaw = \
            self.lib.modeAbs

    @property
    def s(self) -> np.ndarray:
        """The rigid body's state [eta, omega] (rad, rad/s)."""
        return self.motors.state

    @s.setter
    def s(self, value) -> None:
        """A new start: the body at value, the motors at the hover thrust."""
        self.motors.reset(np.array(value, dtype=float))

    @property
    def disturbance(self) -> np.ndarray:
        """N m on the body, beside the motors' torque."""
        return np.array(self.motors.options.disturbance)

    @disturbance.setter
    def disturbance(self, value) -> None:
        self.motors.options = replace(self.motors.options,
                                      disturbance=tuple(float(v) for v in value))

    def boot(self, ticks=None):
        """ticks (default: one sample's worth) disarmed at the plant's state, then armed: the
        adapter's measurement window is full when it starts, as after any stay on the
        ground."""
        self.lib.environmentSetArmed(False)
        for _ in range(ticks or round(self.config.controller.sample_time / TICK)):
            self.run_tick(move=False)
        self.lib.environmentSetArmed(True)

    def command(self, eta_d, thrust=HOVER_THRUST):
        """A manual attitude set point (deg, legacy pitch), as the commander writes it."""
        sp = self.setpoint
        sp.attitude.roll = math.degrees(eta_d[0])
        sp.attitude.pitch = -math.degrees(eta_d[1])
        sp.attitude.yaw = math.degrees(math.remainder(eta_d[2], 2 * math.pi))
        sp.thrust = thrust

    def fill(self):
        """state_t and sensorData_t from the plant's state s."""
        phi, theta, psi, wx, wy, wz = self.s
        self.state.attitude.roll = math.degrees(phi)
        self.state.attitude.pitch = -math.degrees(theta)
        self.state.attitude.yaw = math.degrees(math.remainder(psi, 2 * math.pi))
        gyro = np.degrees([wx, wy, wz]) + np.array(self.gyro_vibration(self.tick))
        self.sensors.gyro.x, self.sensors.gyro.y, self.sensors.gyro.z = self.gyro_filter(gyro)

    def run_tick(self, move=True, fill=True):
        """One stabilizer tick, then the NMPC task; move: the plant advances one tick with the
        motor commands held (the torque they ask for is returned); fill: the firmware's
        structs are refilled first."""
        if fill:
            self.fill()
        self.lib.controllerOutOfTree(self.control, self.setpoint, self.sensors, self.state,
                                     self.tick)
        legacy = self.control.controlMode == self.lib.controlModeLegacy
        assert legacy or self.control.controlMode == self.lib.controlModeForceTorque
        commands = motor_commands(self.control, legacy)
        u = body_torque(commands / THRUST_FULL_SCALE * THRUST_MAX)
        if move:
            self.motors.advance_tick(commands)
        self.lib.controllerNmpcWorkerRun()
        self.tick += 1
        return u

    def torque(self):
        return (self.control.torqueX, self.control.torqueY, self.control.torqueZ)

    def log(self, name, ctype="float"):
        """The value of the LOG variable nmpc.<name>."""
        address = self.lib.environmentLogVariable(name.encode())
        assert address != self.ffi.NULL, name
        return self.ffi.cast(f"{ctype} *", address)[0]

    def set_param(self, name, value):
        address = self.lib.environmentParamVariable(name.encode())
        assert address != self.ffi.NULL, name
        self.ffi.cast("uint8_t *", address)[0] = value


def fresh_firmware(adapter):
    """The firmware as after boot, armed: the adapter's parameters at their defaults, the
    position controller's tilt limits the firmware's (20 deg), the controller initialized."""
    _, ffi, lib = adapter
    for name, value in (("usePid", 0), ("pidFallback", 1)):
        ffi.cast("uint8_t *", lib.environmentParamVariable(name.encode()))[0] = value
    lib.environmentSetTiltLimits(20.0, 20.0)
    lib.environmentSetArmed(True)
    lib.controllerOutOfTreeInit()


def test_tracking_matches_simulate(adapter, tmp_path):
    """The paper scenario through the firmware's units, power distribution and lagging motors
    tracks as `attitude-nmpc simulate --plant motors` does (c-rti, float, the same config and
    motors, the torque one sample late as in the app's pipeline). The float controller with
    the lag is sensitive (docs/method.md §12.4: its QPs' conditioning): simulate's own RMS
    moves by up to 11 % when the motors' time constant moves by 1 ms (69, 69.5, 70, 70.5,
    71 ms: phi 2.31-2.56, theta 2.39-2.65, psi 6.50-6.83 deg, measured; up to 18 % at the
    former 20 deg limit), so the reference is the range of those five runs. With the ideal
    gyro of simulate, within 10 % of that range (measured: inside it). The firmware's 80 Hz
    gyro low-pass delays the rates by about 2.8 ms (its group delay sqrt(2) / (2 pi 80 Hz)),
    which this loop, a sample late on 72 ms motors, pays for on roll: measured 10 % more roll
    RMS than with the ideal gyro, 3 % above the range's top (theta and psi within 1 % of its
    bottom); at the former 20 deg limit 5 % to 29 % more than the ideal gyro at 69.5, 70 and
    70.5 ms, 15 % above the range. Bound 35 % above the range."""
    config, _, lib = adapter
    references = []
    for time_constant in MOTOR_TIME_CONSTANT + np.array([-1e-3, -5e-4, 0.0, 5e-4, 1e-3]):
        out = tmp_path / f"simulate_{time_constant}"
        assert cli.main(["simulate", str(CRAZYFLIE_TOML), "--controller", "c-rti",
                         "--precision", "float", "--input-delay", "--plant", "motors",
                         "--motor-time-constant", repr(float(time_constant)), "--out",
                         str(out)]) == 0
        references.append(json.loads((out / "metrics.json").read_text())[
            "rms_angle_error_deg"])
    low, high = np.min(references, axis=0), np.max(references, axis=0)
    scenario = scenarios.paper(config)
    period = round(config.controller.sample_time / TICK)

    def rms_error(gyro_filter):
        fresh_firmware(adapter)
        assert lib.controllerOutOfTreeTest()
        loop = FirmwareLoop(adapter, gyro_filter=gyro_filter)
        loop.boot()
        error = np.zeros((scenario.length, 3))
        worst_motor_ratio = 0.0
        for k in range(scenario.length):
            eta_d = scenario.eta_d(k)
            error[k] = loop.s[:3] - eta_d
            loop.command(eta_d)
            for _ in range(period):
                loop.run_tick()
                worst_motor_ratio = max(worst_motor_ratio,
                                        motor_forces(loop.control).max() / THRUST_MAX)
        # The torque boxes of crazyflie.toml fit the motors: none saturates at hover thrust.
        assert worst_motor_ratio < 1.0
        return np.degrees(np.sqrt(np.mean(error**2, axis=0)))

    ideal, filtered = rms_error(False), rms_error(True)
    print(f"RMS angle error {ideal} deg (ideal gyro), {filtered} deg (80 Hz low-pass), "
          f"simulate {low} .. {high} deg")
    assert np.all((0.90 * low <= ideal) & (ideal <= 1.10 * high))
    assert np.all((0.90 * low <= filtered) & (filtered <= 1.35 * high))


def test_zero_output_while_disarmed_and_fresh_start_on_rearm(adapter):
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    tilt = np.array([0.1, -0.05, 0.2, 0.3, 0.2, -0.1])

    def run(loop, samples):
        torques = []
        for _ in range(samples * period):
            loop.run_tick()
            torques.append(loop.torque())
        return torques

    # A clean start: init, armed, from the tilted state.
    fresh_firmware(adapter)
    clean = FirmwareLoop(adapter)
    clean.s = tilt.copy()
    clean.command([0.0, 0.0, 0.0])
    clean.boot()
    clean_torques = run(clean, 5)
    # The first sample's torque is zero (the first step is in the task), then it acts.
    assert clean_torques[:period] == [(0.0, 0.0, 0.0)] * period
    assert clean_torques[period][0] < 0.0

    # Flying, then disarmed by the supervisor, then armed with thrust 0: exactly zero output.
    loop = FirmwareLoop(adapter)
    loop.s = tilt.copy()
    loop.command([0.2, 0.1, -0.3])
    run(loop, 20)
    assert any(loop.torque())
    resets = lib.environmentPositionResets()
    lib.environmentSetArmed(False)
    for thrust, armed in ((HOVER_THRUST, False), (0.0, True)):
        lib.environmentSetArmed(armed)
        loop.command([0.2, 0.1, -0.3], thrust=thrust)
        for _ in range(3 * period):
            u = loop.run_tick()
            assert loop.torque() == (0.0, 0.0, 0.0) and loop.control.thrustSi == 0.0
            assert np.all(u == 0.0)
    assert lib.environmentPositionResets() > resets  # the position controller is reset too

    # Re-armed: the NMPC starts afresh, exactly as after init (its set points and memory
    # included), whatever it did before and whatever tick the stabilizer is at.
    loop.s = tilt.copy()
    loop.gyro_filter = GyroLowPass()  # the same sensor history as the clean start's
    loop.command([0.0, 0.0, 0.0])
    loop.boot()
    assert run(loop, 5) == clean_torques


def test_conventions_and_modes(adapter):
    """The legacy pitch sign, the gyro, the yaw wrap, and the position mode's thrust and
    attitude from positionController."""
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    fresh_firmware(adapter)

    def first_torque(s=(0.0,) * 6, eta_d=(0.0, 0.0, 0.0)):
        """The loop after the torque of a fresh start's first step (at s) is applied."""
        lib.controllerOutOfTreeInit()
        loop = FirmwareLoop(adapter)
        loop.s = np.array(s, dtype=float)
        loop.command(eta_d)
        loop.boot()
        for _ in range(period + 1):
            loop.run_tick(move=False)
        return loop

    # theta_d = +5 deg (setpoint_t pitch -5 deg) needs a positive torque about y; an estimate
    # of theta = +5 deg (state_t pitch -5 deg) a negative one.
    loop = first_torque(eta_d=(0.0, math.radians(5.0), 0.0))
    assert loop.control.torqueY > 0 and loop.setpoint.attitude.pitch == pytest.approx(-5.0)
    assert first_torque(s=(0.0, math.radians(5.0), 0, 0, 0, 0)).control.torqueY < 0
    # A positive body rate about x (the gyro, as is) is damped by a negative torque.
    assert first_torque(s=(0, 0, 0, math.radians(30.0), 0, 0)).control.torqueX < 0
    # Yaw across +-180 deg: at 179 deg with the set point at -179 deg the turn is +2 deg.
    loop = first_torque(s=(0, 0, math.radians(179.0), 0, 0, 0),
                        eta_d=(0.0, 0.0, math.radians(-179.0)))
    assert loop.control.torqueZ > 0

    # Position mode (thrust 0 in the set point, as the high-level commander sends it): the
    # thrust and the attitude come from positionController; yaw in modeDisable holds the
    # heading at arming (30 deg), not 0.
    lib.environmentSetPositionOutput(40000.0, 5.0, 0.0)
    lib.controllerOutOfTreeInit()
    loop = FirmwareLoop(adapter)
    loop.s = np.array([0.0, 0.0, math.radians(30.0), 0.0, 0.0, 0.0])
    loop.command([0.0, 0.0, 0.0], thrust=0.0)
    sp = loop.setpoint
    sp.mode.x = sp.mode.y = sp.mode.z = lib.modeAbs
    sp.mode.roll = sp.mode.pitch = sp.mode.yaw = lib.modeDisable
    loop.boot()
    loop.tick = 1  # positionController runs at ticks 10, 20, ...
    for _ in range(2 * period + 1):  # positionController runs at ticks 10, 20, ...
        loop.run_tick(move=False)
    assert loop.control.thrustSi == pytest.approx(40000.0 / THRUST_FULL_SCALE * 4 * THRUST_MAX,
                                                  rel=1e-6)
    assert loop.control.torqueX > 0  # toward the position controller's 5 deg of roll
    assert abs(loop.control.torqueZ) < 0.05 * config.constraints.torque_max[2]


def fly(loop, ticks, record=None):
    """ticks stabilizer ticks; record(loop) after each, its values returned as an array."""
    values = []
    for _ in range(ticks):
        loop.run_tick()
        if record is not None:
            values.append(record(loop))
    return np.array(values)


def test_hand_back_to_the_pid_and_back_in_flight(adapter):
    """nmpc.usePid in flight, NMPC -> PID -> NMPC, in yaw-rate mode at a heading of 60 deg,
    with a roll set point of 5 deg: the PID takes over at the next position tick, started as
    from the ground (its integrators reset once, its yaw target the current heading), then flies
    alone: its output left as it wrote it on the ticks its 500 Hz loop skips, no resets of its
    integrators or of the position controller's. Back to the NMPC, it starts from the current
    attitude and heading. Through both switches the attitude stays continuous."""
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    fresh_firmware(adapter)
    loop = FirmwareLoop(adapter)
    heading = math.radians(60.0)
    loop.s = np.array([0.0, 0.0, heading, 0.0, 0.0, 0.0])
    loop.command([math.radians(5.0), 0.0, 0.0])
    loop.setpoint.mode.yaw = lib.modeVelocity  # attitudeRate.yaw = 0: hold the heading
    attitude = lambda lp: np.degrees(lp.s.copy())
    nmpc_before = fly(loop, 1000, attitude)  # 1 s: settled at 5 deg of roll

    loop.set_param("usePid", 1)
    switch_tick = loop.tick
    resets, position_resets = lib.environmentPidResets(), lib.environmentPositionResets()
    calls = lib.environmentPidCalls()
    pid_flight, outputs = [], []
    for _ in range(1500):
        loop.run_tick()
        pid_flight.append(attitude(loop))
        c = loop.control
        outputs.append((loop.tick - 1, c.controlMode, c.roll, c.pitch, c.yaw, c.thrust))
    pid_flight = np.array(pid_flight)
    legacy = [o for o in outputs if o[1] == lib.controlModeLegacy]
    first_pid_tick = legacy[0][0]
    # The PID flies from the first position tick (every 10th) after the switch, every tick.
    assert first_pid_tick % 10 == 0 and first_pid_tick - switch_tick < 10
    assert len(legacy) == len(outputs) - (first_pid_tick - switch_tick)
    assert lib.environmentPidCalls() - calls == len(legacy) + 1  # + the zero-thrust start
    # Its start: its integrators reset at that tick only, none later (at most the two calls of
    # its start, the zero-thrust one and the first real one); the position controller's too.
    assert lib.environmentPidResets() - resets <= 3
    assert lib.environmentPositionResets() - position_resets <= 3
    # On the ticks its attitude loop skips (odd ticks) roll, pitch and yaw are what it wrote at
    # the tick before: nobody touches them; and it does command them.
    by_tick = {o[0]: o for o in legacy}
    skipped = [o for o in legacy if o[0] % 2 == 1 and o[0] - 1 in by_tick]
    assert skipped and all(o[2:5] == by_tick[o[0] - 1][2:5] for o in skipped)
    assert any(o[2] != 0 for o in legacy) and all(o[5] == np.float32(HOVER_THRUST) for o in legacy)
    # Its yaw target is the heading at the switch (the stale one of the PID's boot was 0).
    assert lib.environmentPidYawTarget() == pytest.approx(math.degrees(heading), abs=0.5)

    loop.set_param("usePid", 0)
    nmpc_after = fly(loop, 1000, attitude)
    assert loop.control.controlMode == lib.controlModeForceTorque and loop.log("active", "uint8_t")

    flight = np.vstack([nmpc_before, pid_flight, nmpc_after])
    switches = [len(nmpc_before), len(nmpc_before) + len(pid_flight)]
    settled = slice(500, len(nmpc_before))  # the NMPC's own hold, before any switch
    # Continuity: the heading held within 1 deg (not turned to 0), roll within 1.5 deg of its
    # 5 deg set point through both switches (the NMPC's own hold: within 0.1 deg), no jump of
    # the attitude between ticks larger than the NMPC's own steps while it settled from level.
    print("roll range NMPC/PID/NMPC:", [(round(f[:, 0].min(), 3), round(f[:, 0].max(), 3))
                                       for f in (nmpc_before[settled], pid_flight, nmpc_after)],
          "heading range", flight[:, 2].min(), flight[:, 2].max())
    assert np.all(np.abs(flight[:, 2] - 60.0) < 1.0)
    assert np.all(np.abs(flight[switches[0]:, 0] - 5.0) < 1.5)
    assert np.all(np.abs(flight[switches[0]:, 1]) < 1.5)
    own_step = np.abs(np.diff(nmpc_before[:, :3], axis=0)).max()
    for k in switches:
        window = flight[k - 1:k + 200, :3]
        assert np.abs(np.diff(window, axis=0)).max() <= own_step


def test_refusals_zero_torque_then_hand_back_or_cut(adapter):
    """NaN and out-of-range set points. An out-of-range roll (90 deg) is held at the limit
    (20.25 deg), a huge yaw (1e30 deg) wrapped: neither is refused. A NaN roll for one sample:
    that step is refused, its zero torque applied, then the NMPC flies on (an infinite roll,
    a NaN roll rate alike; the rate is not integrated). NaN for K = 3
    samples (the default build option): the PID takes over (nmpc.usePid set, handBack); with
    nmpc.pidFallback = 0 the motors are cut instead until the thrust is idle."""
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    limit = math.degrees(0.9 * config.constraints.angle_max)

    def flying():
        fresh_firmware(adapter)
        loop = FirmwareLoop(adapter)
        loop.command([0.0, 0.0, 0.0])
        fly(loop, 50 * period)
        return loop

    loop = flying()
    loop.setpoint.attitude.roll = 90.0
    fly(loop, 3 * period)
    assert math.degrees(loop.log("phiD")) == pytest.approx(limit, rel=1e-5)
    assert loop.log("refused", "uint32_t") == 0 and loop.log("status", "int8_t") >= 0
    loop.setpoint.attitude.roll = 0.0
    loop.setpoint.attitude.yaw = 1e30
    fly(loop, 3 * period)
    assert abs(loop.log("psiD")) <= math.pi and loop.log("status", "int8_t") >= 0
    loop.setpoint.attitude.yaw = 0.0
    fly(loop, 30 * period)

    # One NaN sample: the next result is the refusal, whose zero torque is applied.
    refused = loop.log("refused", "uint32_t")
    loop.setpoint.attitude.roll = float("nan")
    fly(loop, period)  # the last tick is the sample that sends it
    loop.setpoint.attitude.roll = 0.0
    fly(loop, period)  # the next sample takes the refused step's result
    assert loop.log("status", "int8_t") == -3  # NON_FINITE_SETPOINT
    assert loop.torque() == (0.0, 0.0, 0.0) and loop.log("refusals", "uint8_t") == 1
    assert loop.control.thrustSi > 0
    fly(loop, period)
    assert loop.log("status", "int8_t") >= 0 and loop.log("refusals", "uint8_t") == 0
    assert loop.log("refused", "uint32_t") == refused + 1
    assert np.all(np.abs(np.degrees(loop.s[:3])) < 1.0)

    # An infinite roll is refused too (not held at the limit); a NaN rate in rate mode is
    # refused and not integrated: the set point goes on from where it was.
    for mode, field, value in ((lib.modeAbs, "attitude", float("inf")),
                               (lib.modeVelocity, "attitudeRate", float("nan"))):
        loop.setpoint.mode.roll = mode
        loop.setpoint.attitudeRate.roll = 0.0
        fly(loop, 3 * period)
        before = loop.log("phiD")
        setattr(getattr(loop.setpoint, field), "roll", value)
        fly(loop, period)
        setattr(getattr(loop.setpoint, field), "roll", 0.0)
        fly(loop, period)
        assert loop.log("status", "int8_t") == -3 and loop.torque() == (0.0, 0.0, 0.0)
        fly(loop, period)
        assert loop.log("status", "int8_t") >= 0 and loop.log("phiD") == before
    loop.setpoint.mode.roll = lib.modeAbs
    fly(loop, 10 * period)

    # K = 3 NaN samples in a row: their results at the 2nd, 3rd and 4th sample; hand-back.
    loop.setpoint.attitude.roll = float("nan")
    fly(loop, 4 * period)
    assert loop.log("refusals", "uint8_t") == 3 and loop.log("handBack", "uint8_t") == 1
    fly(loop, period)
    assert loop.control.controlMode == lib.controlModeLegacy
    assert lib.environmentParamVariable(b"usePid") and \
        loop.ffi.cast("uint8_t *", lib.environmentParamVariable(b"usePid"))[0] == 1

    # Without the PID fallback: the motors cut after K, and stay cut until the thrust is idle.
    loop = flying()
    loop.set_param("pidFallback", 0)
    loop.setpoint.attitude.roll = float("nan")
    fly(loop, 4 * period)
    assert loop.log("cut", "uint8_t") == 1
    loop.setpoint.attitude.roll = 0.0
    for _ in range(5 * period):
        loop.run_tick(move=False)
        assert loop.control.thrustSi == 0.0 and loop.torque() == (0.0, 0.0, 0.0)
    loop.setpoint.thrust = 0.0
    fly(loop, 1)
    loop.setpoint.thrust = HOVER_THRUST
    fly(loop, 3 * period)
    assert loop.log("cut", "uint8_t") == 0 and loop.control.thrustSi > 0
    assert loop.log("status", "int8_t") >= 0


def test_refusals_to_hand_back_is_a_build_option(tmp_path):
    """NMPC_CF_REFUSALS_TO_HAND_BACK = 1: the first refused step hands the craft to the PID."""
    built = build_adapter(CRAZYFLIE_TOML, tmp_path, ["-DNMPC_CF_REFUSALS_TO_HAND_BACK=1"])
    config, _, lib = built
    period = round(config.controller.sample_time / TICK)
    fresh_firmware(built)
    loop = FirmwareLoop(built)
    loop.command([0.0, 0.0, 0.0])
    loop.boot()
    fly(loop, 20 * period)
    loop.setpoint.attitude.roll = float("nan")
    fly(loop, 2 * period)  # sent at the first sample, its result at the second
    assert loop.log("refusals", "uint8_t") == 1 and loop.log("handBack", "uint8_t") == 1
    fly(loop, period)
    assert loop.control.controlMode == lib.controlModeLegacy


def test_idle_threshold(adapter):
    """Below the firmware's idle thrust (1000 of 65535, controller_lee.c) the output is zero,
    torques included; from it on the NMPC flies."""
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    fresh_firmware(adapter)
    loop = FirmwareLoop(adapter)
    loop.s = np.array([0.1, -0.05, 0.2, 0.3, 0.2, -0.1])
    loop.command([0.0, 0.0, 0.0], thrust=999.0)
    loop.boot()
    for _ in range(3 * period):
        u = loop.run_tick(move=False)
        assert loop.torque() == (0.0, 0.0, 0.0) and loop.control.thrustSi == 0.0
        assert np.all(u == 0.0)
    loop.setpoint.thrust = 1000.0
    for _ in range(period + 1):
        loop.run_tick(move=False)
    assert loop.control.thrustSi > 0 and loop.control.torqueX < 0


def test_mode_change_resets_and_start_in_flight(adapter):
    """Selected in flight (controllerOutOfTreeInit) at a heading of 120 deg in yaw-rate mode:
    the heading is held, not turned to 0. A change of the set point's modes resets the position
    controller once (not every tick) and restarts a rate-mode set point from the current
    angle. In position mode the position controller's tilt limit is the firmware's (20 deg,
    inside the NMPC's set-point limit of 0.9 x 22.5 = 20.25 deg): a 30 deg request is held at
    20 deg by the position controller itself, and the limit is left alone. Raised above the
    NMPC's limit (25 deg), it is lowered to that while the NMPC flies and put back for the
    PID."""
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    fresh_firmware(adapter)
    loop = FirmwareLoop(adapter)
    loop.s = np.array([0.05, 0.0, math.radians(120.0), 0.2, 0.0, 0.1])
    loop.command([0.0, 0.0, 0.0])
    loop.setpoint.mode.yaw = lib.modeVelocity
    heading = fly(loop, 1000, lambda lp: math.degrees(lp.s[2]))
    print("heading after a start in flight at 120 deg:", heading.min(), heading.max())
    assert np.all(np.abs(heading - 120.0) < 2.0) and abs(heading[-1] - 120.0) < 1.0

    # Roll to rate mode (rate 0) while at 5 deg: the set point starts from the current roll.
    loop.command([math.radians(5.0), 0.0, 0.0])
    loop.setpoint.mode.yaw = lib.modeVelocity
    fly(loop, 500)
    resets = lib.environmentPositionResets()
    loop.setpoint.mode.roll = lib.modeVelocity
    loop.setpoint.attitudeRate.roll = 0.0
    roll_at_change = loop.state.attitude.roll  # what the next tick's reset reads
    loop.run_tick(fill=False)
    fly(loop, 300)
    assert lib.environmentPositionResets() == resets + 1
    assert math.degrees(loop.log("phiD")) == pytest.approx(roll_at_change, abs=1e-4)
    assert abs(math.degrees(loop.s[0]) - roll_at_change) < 0.1

    # Position mode: the position controller asks for 30 deg of roll; its own limit holds it.
    lib.environmentSetPositionOutput(HOVER_THRUST, 30.0, 0.0)
    sp = loop.setpoint
    sp.mode.x = sp.mode.y = sp.mode.z = lib.modeAbs
    sp.mode.roll = sp.mode.pitch = lib.modeDisable
    fly(loop, 3 * period)
    limit = math.degrees(0.9 * config.constraints.angle_max)
    assert limit == pytest.approx(20.25, rel=1e-12)
    assert lib.environmentTiltLimit(0) == lib.environmentTiltLimit(1) == 20.0
    assert math.degrees(loop.log("phiD")) == pytest.approx(20.0, rel=1e-6)
    # rLimit raised to 25 deg (a persistent parameter): lowered to the NMPC's limit while it
    # flies, put back for the PID.
    lib.environmentSetTiltLimits(25.0, 20.0)
    fly(loop, 3 * period)
    assert lib.environmentTiltLimit(0) == pytest.approx(limit, rel=1e-6)
    assert lib.environmentTiltLimit(1) == 20.0
    assert math.degrees(loop.log("phiD")) == pytest.approx(limit, rel=1e-5)
    loop.set_param("usePid", 1)
    fly(loop, period)
    assert lib.environmentTiltLimit(0) == 25.0 and lib.environmentTiltLimit(1) == 20.0
    lib.environmentSetPositionOutput(0.0, 0.0, 0.0)


def test_gyro_vibration_is_averaged_out(adapter):
    """Gyro vibration of 100 deg/s amplitude at 100 and 300 Hz (the sample rate's multiples,
    which one tick in ten would alias to a constant rate error: 54 and 7 deg/s after the 80 Hz
    low-pass) and 50 deg/s at 95 Hz (aliased to 5 Hz; the mean passes 5 % of it: 1.5 deg/s,
    0.05 deg of angle at 5 Hz; one tick's gyro would pass 29 deg/s), from a tilt. The
    multiples alone: the first two NMPC steps command the torques of the run without
    vibration to rounding, within 1e-5 u_max (measured at most 4.5e-7; a constant rate error
    of 54 deg/s moves them by 0.8 to 1.1 u_max). Later the two runs part by up to 0.03 deg while
    they settle, and that is the float controller with the lag answering rounding-level state
    differences unevenly (docs/method.md §12.4), not the decimation: an initial roll 1e-9 rad
    off, without vibration, parts them by 0.014 deg too (at 1e-8 rad, 0.2 deg on an earlier
    solver). All three: once settled (the last of 2 s), within 0.15 deg (measured 0.08 deg,
    the 95 Hz part's)."""
    config, _, lib = adapter
    rng = np.random.default_rng(7)
    u_max = np.array(config.constraints.torque_max)

    def hold(vibration, ticks=2000):
        fresh_firmware(adapter)
        loop = FirmwareLoop(adapter)
        loop.s = np.array([0.05, -0.05, 0.1, 0.0, 0.0, 0.0])
        loop.command([0.0, 0.0, 0.0])
        loop.gyro_vibration = vibration
        loop.boot(100)  # the sensors' filter in its steady state, as on the vehicle
        return fly(loop, ticks, lambda lp: np.concatenate((
            np.degrees(lp.s[:3]), [lp.log(name) for name in ("tauX", "tauY", "tauZ")])))

    phases = rng.uniform(0, 2 * math.pi, size=(3, 3))

    def vibration(parts):
        def gyro(tick):
            t = tick * TICK
            return tuple(sum(amplitude * math.sin(2 * math.pi * frequency * t + phases[i, k])
                             for k, (frequency, amplitude) in enumerate(parts))
                         for i in range(3))
        return gyro

    clean = hold(lambda tick: (0.0, 0.0, 0.0))
    first_steps = slice(0, 30)  # the NMPC steps of ticks 10 and 20 (100 Hz)
    multiples = np.abs(hold(vibration([(100, 100), (300, 100)]), 30)[first_steps, 3:]
                       - clean[first_steps, 3:]).max(axis=0) / u_max
    shaken = np.abs(hold(vibration([(100, 100), (300, 100), (95, 50)]))[:, :3] - clean[:, :3])
    settled = shaken[1000:].max(axis=0)
    print("the multiples: the first steps' torques apart by (u_max)", multiples,
          "all: attitude apart once settled, deg", settled, "while settling",
          shaken[:1000].max(axis=0))
    assert np.all(multiples < 1e-5)
    assert np.all(settled < 0.15)


def test_step_cycles_are_the_steps_own(adapter):
    """LOG nmpc.stepCycles counts the step's own cycles: the stub scheduler pre-empts the NMPC
    task halfway through its step for another task's 400 000 cycles (the adapter's hook called
    as the firmware's tasks.c calls it with task_switch_hooks.h: the NMPC task switched out,
    then the other), and the count is the step's 123 457, exactly; without the pre-emption
    the same."""
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    fresh_firmware(adapter)
    loop = FirmwareLoop(adapter)
    loop.command([0.0, 0.0, 0.0])
    loop.boot()
    fly(loop, 3 * period)
    try:
        for own, other in ((123457, 400000), (98765, 0)):
            lib.environmentSetStepCycles(own, other)
            fly(loop, 2 * period)  # steps with it, and their results taken
            assert loop.log("stepCycles", "uint32_t") == own
    finally:
        lib.environmentSetStepCycles(0, 0)


def test_telemetry(adapter):
    """The LOG group nmpc: the torque applied, the set point sent, thrustSi, the step's status,
    work and cycles."""
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    fresh_firmware(adapter)
    loop = FirmwareLoop(adapter)
    loop.s = np.array([0.1, -0.05, 0.2, 0.3, 0.2, -0.1])
    loop.command([0.1, -0.1, 0.3])
    fly(loop, 5 * period)
    assert (loop.log("tauX"), loop.log("tauY"), loop.log("tauZ")) == loop.torque()
    assert loop.log("thrust") == loop.control.thrustSi > 0
    sent = [loop.log(n) for n in ("phiD", "thetaD", "psiD")]
    assert sent == pytest.approx([0.1, -0.1, 0.3], abs=1e-6)
    assert loop.log("status", "int8_t") >= 0 and loop.log("work", "uint16_t") > 0
    assert 0 < loop.log("qpIter", "uint16_t") and loop.log("eps") > 0
    assert loop.log("stepTicks", "uint16_t") == 0 and loop.log("overruns", "uint32_t") == 0


def test_disturbance_and_applied_torque_estimates_logged(adapter):
    """examples/crazyflie.toml has a [disturbance] table (6e-4 / 6e-4 / 1e-4 N m) and an
    [actuator] table (72 ms), so src/Kbuild builds the adapter with NMPC_CF_DISTURBANCE and
    NMPC_CF_LAG: under a constant body torque of 2e-4 / -1.5e-4 / 3e-5 N m (a 0.7 mm / 0.5 mm
    centre-of-mass offset and a drag mismatch) its d_hat (LOG nmpc.dHatX/Y/Z) settles on it
    within 10 % in 3 s, and the hold with it; the applied torque's estimate (tauAppX/Y/Z, the
    controller's own, at the previous sample) is then the steady torque the motors deliver,
    -d, within 10 %."""
    config, _, _ = adapter
    assert config.disturbance is not None and config.actuator is not None
    fresh_firmware(adapter)
    loop = FirmwareLoop(adapter)
    loop.command([0.0, 0.0, 0.0])
    loop.disturbance = np.array([2e-4, -1.5e-4, 3e-5])
    loop.boot()
    fly(loop, 3000)
    d_hat = np.array([loop.log(f"dHat{axis}") for axis in "XYZ"])
    applied = np.array([loop.log(f"tauApp{axis}") for axis in "XYZ"])
    print("d_hat", d_hat, "applied", applied, "attitude", np.degrees(loop.s[:3]))
    assert np.all(np.abs(d_hat / loop.disturbance - 1.0) < 0.10)
    assert np.all(np.abs(applied / -loop.disturbance - 1.0) < 0.10)
    assert np.all(np.abs(np.degrees(loop.s[:3])) < 0.5)


def test_vehicle_checks_fail_for_the_wrong_firmware(adapter, tmp_path):
    """vehicle_checks.h: the crazyflie controller compiles against the Crazyflie 2.1+
    constants (the fixture) but not against the thrust upgrade kit's (THRUST_MAX 0.18 N, CF_MASS
    32.5 g, its THRUST2TORQUE), and the thrust-upgrade controller the other way round."""
    config, _, _ = adapter
    upgrade = {"-DTHRUST_MAX=0.18f", "-DCF_MASS=0.0325f", "-DTHRUST2TORQUE=0.0051648627905205285f"}

    def compiles(name, generated, vehicle):
        done = subprocess.run([*cbuild.compiler(), *adapter_flags(name, generated), *vehicle,
                               "-fsyntax-only", str(APP / "src" / "controller_nmpc.c")],
                              capture_output=True, text=True)
        return done.returncode == 0, done.stderr

    generated = tmp_path / "cf"
    generate(CRAZYFLIE_TOML, generated, config.name)
    assert compiles(config.name, generated, [])[0]
    ok, errors = compiles(config.name, generated, sorted(upgrade))
    assert not ok and "uses under 90 %" in errors
    upgraded = tmp_path / "upgrade"
    generate(EXAMPLES / "crazyflie_thrust_upgrade.toml", upgraded, "upgrade")
    assert compiles("upgrade", upgraded, sorted(upgrade))[0]
    ok, errors = compiles("upgrade", upgraded, [])
    assert not ok and "does not fit this" in errors
    # The firmware's set-point tilt limit must be admissible: 20 deg is within 0.9 x 22.5 deg,
    # so is 20.2 deg; 20.3 deg is not (nor is 20 deg with the set points held within 85 %).
    assert compiles(config.name, generated, ["-DPID_VEL_ROLL_MAX=20.2f"])[0]
    for flags in (["-DPID_VEL_ROLL_MAX=20.3f"], ["-DPID_VEL_PITCH_MAX=20.3f"],
                  ["-DNMPC_CF_SETPOINT_FRACTION=0.85f"]):
        ok, errors = compiles(config.name, generated, flags)
        assert not ok and "tilt limit (PID_VEL_ROLL_MAX, PID_VEL_PITCH_MAX)" in errors, flags


@pytest.mark.skipif(not (shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm")),
                    reason="the Arm cross toolchain or qemu-system-arm is not installed")
def test_cost_per_stabilizer_tick_on_the_target(tmp_path):
    """examples/crazyflie_app/qemu on the Cortex-M4F at the firmware's -Os (QEMU counts
    instructions): the 1 kHz loop's share stays a small part of a tick, the task's step fits
    one sample."""
    config = load_config(CRAZYFLIE_TOML)
    generated = tmp_path / "nmpc"
    assert cli.main(["generate", str(CRAZYFLIE_TOML), "-o", str(generated), "--precision",
                     "float", "--name", config.name]) == 0
    scenario = target_build.write_scenario_source(config, tmp_path / "scenario.c")
    build = target_build.cmake_build(APP / "qemu", tmp_path / "build", cross=True,
                                     optimization="-Os", defines={
        "CONTROLLER_DIR": str(generated), "CONTROLLER_NAME": config.name,
        "FIRMWARE_SCENARIO": str(scenario)})
    tools = target_build.find_tools(need_qemu=True)
    console = tmp_path / "console.txt"
    subprocess.run(target_build.qemu_command(tools.qemu, build / "crazyflie_app_timing.elf",
                                             console), check=True, timeout=300)
    lines = {line.split()[0]: line.split()[1:]
             for line in console.read_text().splitlines() if line}
    assert lines["end"] == ["0"] and lines["crazyflie_app"][2] == "1500"
    tick_mean, tick_max = map(int, lines["tick"])
    task_mean, task_max = map(int, lines["task"])
    print(f"per stabilizer tick: mean {tick_mean}, max {tick_max} instructions; "
          f"NMPC task per sample: mean {task_mean}, max {task_max} instructions")
    # At 168 MHz a tick is 168 000 cycles, shared with the estimator and the rest of the loop;
    # the adapter keeps under 1 % of it. A sample (10 ticks) is 1.68 M cycles.
    assert 0 < tick_max < 1680
    assert 0 < task_mean < task_max < 1_680_000
    # The closed loop ends near the set point (within the scenario's 0.1 s hold).
    final = np.array([float(v) for v in lines["final_decimal"]])
    assert np.all(np.isfinite(final))
    assert np.all(np.abs(final[:3]) < config.constraints.angle_max)


def test_adapter_refuses_to_build_without_a_choice_of_headers(tmp_path):
    """Neither CRAZYFLIE_FW (the firmware's build) nor NMPC_CF_STUBS: an #error, not a silent
    build against the stubs' layouts."""
    done = subprocess.run([*cbuild.compiler(), "-std=c11", "-fsyntax-only",
                           f"-I{APP / 'stubs'}", str(APP / "src" / "controller_nmpc.c")],
                          capture_output=True, text=True)
    assert done.returncode != 0
    assert "define CRAZYFLIE_FW (the firmware's build) or NMPC_CF_STUBS" in done.stderr
