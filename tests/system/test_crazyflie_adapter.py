"""The Crazyflie app's adapter (examples/crazyflie_app/src/controller_nmpc.c) in closed loop, in
the firmware's units, without the firmware: the adapter and a generated float controller built
for the host against the stubs (NMPC_CF_STUBS), driven tick by tick at 1 kHz as the stabilizer
drives it, the NMPC task's body run after each tick, the firmware's power distribution
(controlModeForceTorque) between it and a rigid-body plant."""
from __future__ import annotations

import json
import math
import shutil
import subprocess

import numpy as np
import pytest

from attitude_nmpc import cli
from attitude_nmpc.build import cbuild
from attitude_nmpc.simulation import plant, scenarios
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
void environmentSetMicros(uint64_t micros);
void environmentSetPositionOutput(float thrust, float roll, float pitch);
uint32_t environmentPositionResets(void);
uint32_t environmentPidCalls(void);
size_t environmentStructSize(int which);
"""


@pytest.fixture(scope="module")
def adapter(tmp_path_factory):
    """(config, ffi, lib): the adapter, the stand-ins and the crazyflie controller, generated
    by the CLI as the app's Makefile does, in one host library."""
    import cffi

    work = tmp_path_factory.mktemp("crazyflie_adapter")
    config = load_config(CRAZYFLIE_TOML)
    generated = work / "nmpc"
    assert cli.main(["generate", str(CRAZYFLIE_TOML), "-o", str(generated), "--precision",
                     "float", "--name", config.name]) == 0
    cc = cbuild.compiler()
    objects = []
    for source in sorted(generated.glob("*.c")):  # the controller itself: C99
        objects.append(work / f"{source.stem}.o")
        subprocess.run([*cc, *cbuild.STRICT_FLAGS, "-O2", "-fPIC", "-c", str(source), "-o",
                        str(objects[-1])], check=True)
    c11 = [flag if flag != "-std=c99" else "-std=c11" for flag in cbuild.STRICT_FLAGS]
    library = work / "libcrazyflie_app.so"
    subprocess.run([*cc, *c11, "-O2", *cbuild.SHARED, "-DNMPC_CF_STUBS",
                    f"-DNMPC_CONTROLLER={config.name}",
                    f"-DNMPC_CONTROLLER_UPPER={config.name.upper()}",
                    f'-DNMPC_CONTROLLER_HEADER="{config.name}.h"', f"-I{generated}",
                    f"-I{APP / 'stubs'}", f"-I{EXAMPLES / 'firmware'}",
                    str(APP / "src" / "controller_nmpc.c"),
                    str(APP / "stubs" / "firmware_environment.c"), *map(str, objects),
                    "-o", str(library), "-lm"], check=True)
    ffi = cffi.FFI()
    ffi.cdef(_CDEF)
    lib = ffi.dlopen(str(library))
    sizes = [ffi.sizeof(t) for t in ("setpoint_t", "sensorData_t", "state_t", "control_t")]
    assert sizes == [lib.environmentStructSize(i) for i in range(4)] == [152, 56, 80, 20]
    lib.environmentSetMaxThrust(4 * THRUST_MAX)  # powerDistributionGetMaxThrust()
    return config, ffi, lib


def motor_forces(control) -> np.ndarray:
    """The firmware's power distribution of controlModeForceTorque, from its documentation:
    per motor thrust/4 -+ roll -+ pitch -+ yaw parts (M1 front right, M2 back right, M3 back
    left, M4 front left), the roll and pitch parts tau / (4 a) with the lever
    a = ARM_LENGTH / sqrt(2), the yaw part tau_z / (4 THRUST2TORQUE); each motor clipped at 0,
    converted to PWM (force / THRUST_MAX * 65535), then all lowered by the excess of the
    highest over 65535 (powerDistributionCap), idle thrust 0. Returns the forces, N."""
    arm = 0.707106781 * ARM_LENGTH
    roll = 0.25 / arm * control.torqueX
    pitch = 0.25 / arm * control.torqueY
    yaw = 0.25 * control.torqueZ / THRUST2TORQUE
    thrust = 0.25 * control.thrustSi
    forces = np.array([thrust - roll - pitch - yaw, thrust - roll + pitch + yaw,
                       thrust + roll + pitch - yaw, thrust + roll - pitch + yaw])
    pwm = np.trunc(np.maximum(forces, 0.0) / THRUST_MAX * THRUST_FULL_SCALE)
    pwm = np.maximum(pwm - max(pwm.max() - THRUST_FULL_SCALE, 0.0), 0.0)
    return pwm / THRUST_FULL_SCALE * THRUST_MAX


def body_torque(forces: np.ndarray) -> np.ndarray:
    """The torque the four motor forces put on the body (the inverse of the distribution)."""
    arm = 0.707106781 * ARM_LENGTH
    f1, f2, f3, f4 = forces
    return np.array([arm * (-f1 - f2 + f3 + f4), arm * (-f1 + f2 + f3 - f4),
                     THRUST2TORQUE * (-f1 + f2 - f3 + f4)])


class FirmwareLoop:
    """The stabilizer's view of the plant: state_t, sensorData_t and setpoint_t filled as the
    firmware fills them (degrees, the legacy pitch sign, the gyro in deg/s), one call of the
    out-of-tree controller per 1 kHz tick, the NMPC task's body after it."""

    def __init__(self, adapter):
        self.config, self.ffi, self.lib = adapter
        ffi = self.ffi
        self.control = ffi.new("control_t *")
        self.setpoint = ffi.new("setpoint_t *")
        self.sensors = ffi.new("sensorData_t *")
        self.state = ffi.new("state_t *")
        self.s = np.zeros(6)  # [eta, omega], rad, rad/s, right-handed
        self.tick = 1  # the stabilizer starts counting at 1
        self.setpoint.mode.roll = self.setpoint.mode.pitch = self.setpoint.mode.yaw = \
            self.lib.modeAbs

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
        self.sensors.gyro.x, self.sensors.gyro.y, self.sensors.gyro.z = (
            math.degrees(wx), math.degrees(wy), math.degrees(wz))

    def run_tick(self, move=True, fill=True):
        """One stabilizer tick, then the NMPC task; move: the plant advances one tick under
        the motors' torque (returned); fill: the firmware's structs are refilled first."""
        if fill:
            self.fill()
        self.lib.environmentSetMicros(self.tick * 1000)
        self.lib.controllerOutOfTree(self.control, self.setpoint, self.sensors, self.state,
                                     self.tick)
        assert self.control.controlMode == self.lib.controlModeForceTorque
        u = body_torque(motor_forces(self.control))
        if move:
            self.s = plant.integrate_sample(self.s, u, self.config.vehicle.inertia, TICK, 1)
        self.lib.controllerNmpcWorkerRun()
        self.tick += 1
        return u

    def torque(self):
        return (self.control.torqueX, self.control.torqueY, self.control.torqueZ)


def test_tracking_matches_simulate(adapter, tmp_path):
    """The paper scenario through the firmware's units and power distribution tracks as
    `attitude-nmpc simulate` does (c-rti, float, the same config, the torque one sample late
    as in the app's pipeline)."""
    config, _, lib = adapter
    out = tmp_path / "simulate"
    assert cli.main(["simulate", str(CRAZYFLIE_TOML), "--controller", "c-rti", "--precision",
                     "float", "--input-delay", "--out", str(out)]) == 0
    reference = json.loads((out / "metrics.json").read_text())

    scenario = scenarios.paper(config)
    period = round(config.controller.sample_time / TICK)
    lib.environmentSetArmed(True)
    lib.controllerOutOfTreeInit()
    assert lib.controllerOutOfTreeTest()
    loop = FirmwareLoop(adapter)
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
    rms = np.degrees(np.sqrt(np.mean(error**2, axis=0)))
    ratio = rms / np.array(reference["rms_angle_error_deg"])
    print(f"RMS angle error {rms} deg, simulate {reference['rms_angle_error_deg']}, "
          f"ratio {ratio}, highest motor {worst_motor_ratio:.3f} of THRUST_MAX")
    assert np.all(np.abs(ratio - 1.0) <= 0.10), ratio
    # The torque boxes of crazyflie.toml fit the motors: no motor saturates at hover thrust.
    assert worst_motor_ratio < 1.0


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
    lib.environmentSetArmed(True)
    lib.controllerOutOfTreeInit()
    clean = FirmwareLoop(adapter)
    clean.s = tilt.copy()
    clean.command([0.0, 0.0, 0.0])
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
    lib.environmentSetArmed(True)
    loop.s = tilt.copy()
    loop.command([0.0, 0.0, 0.0])
    assert run(loop, 5) == clean_torques


def test_conventions_and_modes(adapter):
    """The legacy pitch sign, the gyro, the yaw wrap, a refused (NaN) estimate, and the
    position mode's thrust and attitude from positionController."""
    config, _, lib = adapter
    period = round(config.controller.sample_time / TICK)
    lib.environmentSetArmed(True)

    def first_torque(s=(0.0,) * 6, eta_d=(0.0, 0.0, 0.0)):
        """The loop after the torque of a fresh start's first step (at s) is applied."""
        lib.controllerOutOfTreeInit()
        loop = FirmwareLoop(adapter)
        loop.s = np.array(s, dtype=float)
        loop.command(eta_d)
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

    # A NaN estimate from the next sample on: that sample still applies the step of the last
    # valid one; the steps of the NaN ones refuse their input and that torque stays.
    loop.state.attitude.roll = float("nan")
    for _ in range(period):  # up to the next sample (ticks_active 20)
        loop.run_tick(move=False, fill=False)
    torque = loop.torque()
    assert all(math.isfinite(t) for t in torque) and torque[2] > 0
    for _ in range(2 * period):
        loop.run_tick(move=False, fill=False)
    assert loop.torque() == torque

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
    for _ in range(2 * period + 1):  # positionController runs at ticks 10, 20, ...
        loop.run_tick(move=False)
    assert loop.control.thrustSi == pytest.approx(40000.0 / THRUST_FULL_SCALE * 4 * THRUST_MAX,
                                                  rel=1e-6)
    assert loop.control.torqueX > 0  # toward the position controller's 5 deg of roll
    assert abs(loop.control.torqueZ) < 0.05 * config.constraints.torque_max[2]


@pytest.mark.skipif(not (shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm")),
                    reason="the Arm cross toolchain or qemu-system-arm is not installed")
def test_cost_per_stabilizer_tick_on_the_target(tmp_path):
    """examples/crazyflie_app/qemu on the Cortex-M4F (QEMU counts instructions): the 1 kHz
    loop's share stays a small part of a tick, the task's step fits one sample."""
    config = load_config(CRAZYFLIE_TOML)
    generated = tmp_path / "nmpc"
    assert cli.main(["generate", str(CRAZYFLIE_TOML), "-o", str(generated), "--precision",
                     "float", "--name", config.name]) == 0
    scenario = target_build.write_scenario_source(config, tmp_path / "scenario.c")
    build = target_build.cmake_build(APP / "qemu", tmp_path / "build", cross=True, defines={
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
