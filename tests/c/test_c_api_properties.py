"""Property-based tests of the generated C API (paper controller, double and float builds),
called through cffi with random and adversarial states and set points (issue 7, item 5).

The contract, from the generated header (<name>.h, <name>_config.h) and statuses.py:
  * every call returns a status equal to info.status, with a message (not "unknown");
  * u is always finite and |u_i| <= u_max_i exactly, u_max_i being the header's constant in
    the controller's own precision;
  * bad input gets a negative status, u set to zero (the header: "u set to zero and the
    workspace unchanged") and no other write: non-finite x or eta_d, |phi_d| or |theta_d| >=
    the angle limit, Euler rates |x[3..5]| >= the header's bound on plausible rates
    (ABSURD_RATE_MACRO), a NULL pointer, a workspace that init never set up (magic value);
  * nothing is written outside u and info: every buffer handed to the C code sits between
    guard bytes, and x, eta_d and (after bad input) the workspace keep their bytes;
  * after any bad call the next valid call behaves exactly as if the bad call had not
    happened: a second workspace fed only the valid calls stays byte-identical.
Hypothesis runs derandomized with a bounded number of examples: deterministic and quick.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings, strategies as st

from attitude_nmpc.codegen import rti as codegen_rti
from attitude_nmpc import statuses
from attitude_nmpc.config import load_config
from attitude_nmpc.controllers.c_rti import CRtiController
from attitude_nmpc.simulation.plant import Plant, PlantError, PlantOptions

from helpers.paths import PAPER_TOML

pytestmark = pytest.mark.slow  # C builds, whole closed loops or envelope grids: seconds each

# The macro of <name>_config.h that bounds the Euler rates the API accepts (rad/s): larger
# |x[3..5]| are absurd (a broken gyro or estimator) and refused with a negative status.
ABSURD_RATE_MACRO = "RATE_INPUT_MAX"
GUARD_BYTES = 64  # guard zone before and after every buffer passed to the C code
CANARY = 0xA5  # the guard zones' byte; 0xA5A5... is neither a small number nor a NaN
EXAMPLES = 150  # per property and precision: about 2 s for the module on one core
TUMBLING_EXAMPLES = 30  # closed loops of up to TUMBLING_STEPS steps: about 2 s per precision
TUMBLING_STEPS = 200

# No shrinking phase: it can take minutes on a failure of a C call, and the first failing
# example, printed as is, already shows the input.
DETERMINISTIC = settings(derandomize=True, database=None, deadline=None,
                         max_examples=EXAMPLES, phases=(Phase.explicit, Phase.generate),
                         suppress_health_check=[HealthCheck.too_slow])

# The kinds of bad input the strategies produce; "absurd rate" only once the header has a bound
# (test_the_header_defines_the_bounds_the_properties_use fails until then).
BAD_KINDS = ("non-finite x", "non-finite eta_d", "set point at or beyond the limit",
             "absurd rate")
PRECISIONS = ("double", "float")
NUMPY_REAL = {"double": np.float64, "float": np.float32}


def _literal(text: str) -> float:
    return float(text.strip().rstrip("fF"))


def header_constants(config_header: str, NAME: str) -> dict[str, object]:
    """The #define's of <name>_config.h: numbers, or lists for brace initializers (whose
    elements are numbers or earlier macros, {<NAME>_U_MAX_X, ...})."""
    found = {}

    def element(text: str) -> float:
        text = text.strip()
        return found[text[len(NAME) + 1:]] if text.startswith(f"{NAME}_") else _literal(text)

    for macro, value in re.findall(rf"^#define {NAME}_(\w+) (.+?)\s*$", config_header, re.M):
        value = value.replace("\\", "")
        if value.startswith("{"):
            found[macro] = [element(v) for v in value.strip("{} ").split(",")]
        else:
            try:
                found[macro] = _literal(value)
            except ValueError:
                found[macro] = value
    return found


def _continued_defines(text: str) -> str:
    """Join the backslash-continued lines of the brace initializers."""
    return re.sub(r"\\\n\s*", " ", text)


class Api:
    """Raw calls into one build of the generated controller, with guarded buffers."""

    def __init__(self, config, precision: str, build_root):
        self.precision = precision
        self.real = NUMPY_REAL[precision]
        self.controller = CRtiController(config, precision=precision, build_root=build_root)
        self.ffi, self.lib, n = self.controller.ffi, self.controller.lib, self.controller.c_name
        self.name, self.NAME = n, n.upper()
        files = codegen_rti.render(config, n, precision)
        self.header = files[f"{n}.h"]
        self.constants = header_constants(_continued_defines(files[f"{n}_config.h"]), self.NAME)
        # Compare in the controller's own precision: the C constants are these numbers.
        self.u_max = np.array(self.constants["U_MAX"], dtype=self.real)
        self.angle_max = self.real(self.constants["ANGLE_MAX"])
        bound = self.constants.get(ABSURD_RATE_MACRO)
        self.rate_bound = None if bound is None else self.real(bound)
        self.magic = codegen_rti.INITIALIZED_MARK
        self.codes = dict(self.ffi.typeof(f"{n}_status").elements)  # value -> enum name
        self.bad_kinds = BAD_KINDS if self.rate_bound is not None else BAD_KINDS[:-1]
        self._fn = {f: getattr(self.lib, f"{n}_{f}") for f in
                    ("init", "prepare", "feedback", "step", "status_message")}
        self.real_size = self.ffi.sizeof(f"{n}_real")
        self.info_size = self.ffi.sizeof(f"{n}_info")
        self.ws_size = self.ffi.sizeof(f"{n}_workspace")

    # -- guarded buffers ------------------------------------------------------------------
    def guarded(self, ctype: str, size: int, fill: bytes | None = None):
        """A `ctype *` into the middle of a buffer with GUARD_BYTES of canary on each side;
        the interior holds `fill` (default: canary bytes too)."""
        raw = self.ffi.new("unsigned char[]", 2 * GUARD_BYTES + size)
        raw[0:len(raw)] = bytes([CANARY]) * len(raw)
        if fill is not None:
            raw[GUARD_BYTES:GUARD_BYTES + size] = fill
        return Guarded(self.ffi, raw, self.ffi.cast(ctype, raw + GUARD_BYTES), size)

    def workspace(self, initialized: bool = True):
        ws = self.guarded(f"{self.name}_workspace *", self.ws_size, bytes(self.ws_size))
        if initialized:
            assert self._fn["init"](ws.ptr) == 0
        return ws

    def reals(self, values):
        values = list(values)
        packed = np.array(values, dtype=self.real).tobytes()
        return self.guarded(f"{self.name}_real *", len(packed), packed)

    def code(self, suffix: str) -> int:
        """The value of <NAME>_STATUS_<suffix>."""
        return getattr(self.lib, f"{self.NAME}_STATUS_{suffix}")

    def message(self, status: int) -> str:
        return self.ffi.string(self._fn["status_message"](status)).decode()

    def call(self, ws, x_values, eta_d_values, function: str = "step"):
        """One step (or feedback) with guarded x, eta_d, u and info; returns a Call."""
        x, eta_d = self.reals(x_values), self.reals(eta_d_values)
        u = self.guarded(f"{self.name}_real *", 3 * self.real_size)
        info = self.guarded(f"{self.name}_info *", self.info_size)
        status = self._fn[function](ws.ptr, x.ptr, eta_d.ptr, u.ptr, info.ptr)
        return Call(self, status, x, eta_d, u, info)

    def step_raw(self, *pointers):
        return self._fn["step"](*pointers)


class Guarded:
    def __init__(self, ffi, raw, ptr, size):
        self.ffi, self.raw, self.ptr, self.size = ffi, raw, ptr, size
        self.initial = bytes(ffi.buffer(raw))

    def interior(self) -> bytes:
        return bytes(self.ffi.buffer(self.raw))[GUARD_BYTES:GUARD_BYTES + self.size]

    def guards_intact(self) -> bool:
        now = bytes(self.ffi.buffer(self.raw))
        return (now[:GUARD_BYTES] == self.initial[:GUARD_BYTES]
                and now[GUARD_BYTES + self.size:] == self.initial[GUARD_BYTES + self.size:])

    def unchanged(self) -> bool:
        return bytes(self.ffi.buffer(self.raw)) == self.initial


class Call:
    """The outcome of one guarded call."""

    def __init__(self, api: Api, status, x, eta_d, u, info):
        self.api, self.status, self.x, self.eta_d, self.u_buffer, self.info_buffer = (
            api, int(status), x, eta_d, u, info)
        self.u = np.frombuffer(u.interior(), dtype=api.real).astype(float)
        self.info = info.ptr[0]

    def info_fields(self) -> dict[str, object]:
        fields = {}
        for name, _ in self.api.ffi.typeof(f"{self.api.name}_info").fields:
            value = getattr(self.info, name)
            fields[name] = value if isinstance(value, int) else np.float64(value).tobytes()
        return fields

    def check_common(self):
        """The invariants of every call that got a workspace and the four buffers."""
        api = self.api
        assert self.status == self.info.status
        assert self.status in api.codes, f"status {self.status} is not in the header's enum"
        message = api.message(self.status)
        assert message and message != "unknown status"
        assert message == statuses.status_message(self.status)
        assert np.all(np.isfinite(self.u)), f"non-finite torque {self.u} (status {self.status})"
        assert np.all(np.abs(self.u) <= api.u_max), f"|u| = {np.abs(self.u)} > {api.u_max}"
        for buffer, what in ((self.u_buffer, "u"), (self.info_buffer, "info")):
            assert buffer.guards_intact(), f"write outside {what}"
        assert self.x.unchanged() and self.eta_d.unchanged(), "x or eta_d was written"


# -- strategies ---------------------------------------------------------------------------
def _floats(api: Api, **options):
    """Floats of the controller's precision (so that C receives exactly the drawn value)."""
    for key in ("min_value", "max_value"):
        if key in options:
            options[key] = float(api.real(options[key]))
    return st.floats(width=64 if api.precision == "double" else 32, **options)


def _symmetric(values):
    return [s * v for v in values for s in (1.0, -1.0)]


HALF_PI = math.pi / 2


def angles(api: Api):
    """State angles: moderate, around and beyond +-90 deg, and anything finite."""
    near_90 = _symmetric([HALF_PI, np.nextafter(HALF_PI, 0), np.nextafter(HALF_PI, 4),
                          HALF_PI - 1e-7, HALF_PI + 1e-7, HALF_PI - 1e-3, math.pi])
    return st.one_of(_floats(api, min_value=-0.2, max_value=0.2),
                     _floats(api, min_value=-4.0, max_value=4.0),
                     st.sampled_from([float(api.real(a)) for a in near_90]),
                     _floats(api, allow_nan=False, allow_infinity=False))


def plausible_rates(api: Api):
    """Euler rates the API must accept: below the header's bound (or any finite value when
    the header defines none), huge ones included."""
    bound = float(api.rate_bound) if api.rate_bound is not None else None
    wide = (_floats(api, min_value=-bound, max_value=bound, exclude_min=True, exclude_max=True)
            if bound is not None else _floats(api, allow_nan=False, allow_infinity=False))
    return st.one_of(_floats(api, min_value=-3.0, max_value=3.0), wide)


def states(api: Api):
    return st.tuples(angles(api), angles(api), angles(api),
                     plausible_rates(api), plausible_rates(api), plausible_rates(api))


def tilt_setpoint(api: Api):
    """|phi_d|, |theta_d| strictly below the angle limit (in the controller's precision)."""
    limit = float(api.angle_max)
    return st.one_of(_floats(api, min_value=-limit, max_value=limit, exclude_min=True,
                             exclude_max=True),
                     st.sampled_from(_symmetric([float(np.nextafter(api.angle_max,
                                                                    api.real(0)))])))


def setpoints(api: Api):
    # Yaw has no limit in (4): a set point many turns away is legal.
    return st.tuples(tilt_setpoint(api), tilt_setpoint(api),
                     _floats(api, min_value=-100.0, max_value=100.0))


@st.composite
def bad_inputs(draw, api: Api):
    """(kind, x, eta_d): a valid pair with exactly one kind of bad entry."""
    x, eta_d = list(draw(states(api))), list(draw(setpoints(api)))
    kind = draw(st.sampled_from(api.bad_kinds))
    if kind == "non-finite x":
        x[draw(st.integers(0, 5))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    elif kind == "non-finite eta_d":
        eta_d[draw(st.integers(0, 2))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
    elif kind == "set point at or beyond the limit":
        limit = float(api.angle_max)
        value = draw(st.one_of(st.just(limit),
                               _floats(api, min_value=limit, allow_infinity=False)))
        eta_d[draw(st.integers(0, 1))] = value * draw(st.sampled_from([1.0, -1.0]))
    else:
        bound = float(api.rate_bound)
        value = draw(st.one_of(st.just(bound),
                               _floats(api, min_value=bound, allow_infinity=False)))
        x[draw(st.integers(3, 5))] = value * draw(st.sampled_from([1.0, -1.0]))
    return kind, x, eta_d


# -- fixtures -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def config():
    return load_config(PAPER_TOML)


@pytest.fixture(scope="module", params=PRECISIONS)
def api(request, config, build_root):
    return Api(config, request.param, build_root)


# -- the properties -----------------------------------------------------------------------
def test_the_header_defines_the_bounds_the_properties_use(api):
    assert api.u_max.shape == (3,) and np.all(api.u_max > 0)
    assert 0 < api.angle_max < HALF_PI
    assert api.rate_bound is not None, (
        f"{api.name}_config.h defines no {api.NAME}_{ABSURD_RATE_MACRO}: the bound above which "
        "Euler rates are refused as absurd")
    # Plausible rates include everything the constraints (4) allow, with a wide margin.
    assert api.rate_bound >= 10 * api.constants["RATE_MAX"]


def test_valid_calls_give_a_bounded_finite_torque(api):
    @DETERMINISTIC
    @given(calls=st.lists(st.tuples(states(api), setpoints(api)), min_size=1, max_size=4))
    def prop(calls):
        # A few steps on one workspace: the warm start carries extreme states forward.
        ws = api.workspace()
        for x, eta_d in calls:
            call = api.call(ws, x, eta_d)
            call.check_common()
            assert call.status >= 0, (f"valid input refused: x = {x}, eta_d = {eta_d}: "
                                      f"{api.message(call.status)}")
            assert ws.guards_intact(), "write outside the workspace"

    prop()


def test_a_tumbling_vehicle_gets_a_bounded_finite_torque_at_every_step(api, config):
    """Closed loops that diverge: with a one-sample input delay (which the controller does not
    model) and a mismatched inertia, the vehicle tumbles through theta = +-90 deg within one
    or two seconds, with Euler rates of hundreds of rad/s, while the warm start carries the
    extreme plans along. Found by the campaign: at b17b4bf about one run in five got a NaN
    torque (status 1, the shifted plan). Steps whose rates the API refuses get u = 0."""
    @settings(DETERMINISTIC, max_examples=TUMBLING_EXAMPLES)
    @given(factors=st.tuples(*[st.floats(0.7, 1.3)] * 3),
           rates=st.tuples(*[st.floats(-5.0, 5.0)] * 3),
           eta_d=st.tuples(tilt_setpoint(api), tilt_setpoint(api), st.floats(-0.5, 0.5)))
    def prop(factors, rates, eta_d):
        plant = Plant(config, PlantOptions(inertia_mismatch=factors, input_delay=True))
        plant.reset([0.0, 0.0, 0.0, *rates])
        ws = api.workspace()
        for _ in range(TUMBLING_STEPS):
            x = plant.measure()
            call = api.call(ws, x, eta_d)
            call.check_common()
            assert call.status >= 0 or np.all(call.u == 0.0)
            try:
                plant.advance(call.u)
            except PlantError:  # |theta| reached 90 deg: the plant's model ends there
                return

    prop()


def test_bad_input_is_refused_with_zero_torque_and_nothing_else_written(api):
    @DETERMINISTIC
    @given(warmup=st.lists(st.tuples(states(api), setpoints(api)), max_size=2),
           bad=bad_inputs(api), function=st.sampled_from(["step", "feedback"]))
    def prop(warmup, bad, function):
        kind, x, eta_d = bad
        ws = api.workspace()
        for x_ok, eta_d_ok in warmup:
            api.call(ws, x_ok, eta_d_ok).check_common()
        before = ws.interior()
        call = api.call(ws, x, eta_d, function)
        call.check_common()
        assert call.status < 0, f"{kind} accepted: x = {x}, eta_d = {eta_d}, status {call.status}"
        expected = {"non-finite x": "NON_FINITE_STATE",
                    "non-finite eta_d": "NON_FINITE_SETPOINT"}.get(kind)
        if expected is not None:
            assert api.codes[call.status] == f"{api.NAME}_STATUS_{expected}"
        assert np.all(call.u == 0.0), f"{kind}: u = {call.u}, the header says zero"
        assert ws.interior() == before and ws.guards_intact(), f"{kind}: the workspace changed"

    prop()


def test_a_bad_call_leaves_no_trace_on_the_next_valid_ones(api):
    valid = st.tuples(st.just("valid"), states(api), setpoints(api))

    @DETERMINISTIC
    @given(sequence=st.lists(st.one_of(valid, bad_inputs(api)), min_size=2, max_size=8))
    def prop(sequence):
        assume(any(kind != "valid" for kind, _, _ in sequence))
        disturbed, clean = api.workspace(), api.workspace()
        for kind, x, eta_d in sequence:
            seen = api.call(disturbed, x, eta_d)
            seen.check_common()
            if kind != "valid":
                assert seen.status < 0
                continue
            reference = api.call(clean, x, eta_d)
            assert seen.status == reference.status
            assert seen.u.tobytes() == reference.u.tobytes()
            assert seen.info_fields() == reference.info_fields()
            assert disturbed.interior() == clean.interior()

    prop()


def test_a_workspace_never_initialized_is_refused(api):
    offset = api.ffi.offsetof(f"{api.name}_workspace_layout", "initialized")
    garbage = st.one_of(st.sampled_from([bytes(api.ws_size), b"\xff" * api.ws_size]),
                        st.binary(min_size=api.ws_size, max_size=api.ws_size))

    @DETERMINISTIC
    @given(content=garbage, x=states(api), eta_d=setpoints(api),
           function=st.sampled_from(["step", "feedback"]))
    def prop(content, x, eta_d, function):
        assume(int.from_bytes(content[offset:offset + 4], "little", signed=True) != api.magic)
        ws = api.guarded(f"{api.name}_workspace *", api.ws_size, content)
        call = api.call(ws, x, eta_d, function)
        call.check_common()
        assert api.codes[call.status] == f"{api.NAME}_STATUS_NOT_INITIALIZED"
        assert np.all(call.u == 0.0)
        assert api._fn["prepare"](ws.ptr) == call.status
        assert ws.unchanged(), "a workspace that was never initialized was written"

    prop()


@pytest.mark.parametrize("function", ["step", "feedback"])
@pytest.mark.parametrize("null", ["ws", "x", "eta_d", "u"])
def test_a_null_pointer_gives_a_negative_status(api, function, null):
    ffi = api.ffi
    ws = api.workspace()
    x, eta_d = api.reals([0.01, -0.02, 0.1, 0.3, -0.2, 0.1]), api.reals([0.02, 0.0, 0.1])
    u = api.guarded(f"{api.name}_real *", 3 * api.real_size)
    info = api.guarded(f"{api.name}_info *", api.info_size)
    before = ws.interior()
    pointers = {"ws": ws.ptr, "x": x.ptr, "eta_d": eta_d.ptr, "u": u.ptr}
    pointers[null] = ffi.NULL
    status = api._fn[function](*pointers.values(), info.ptr)
    assert api.codes[status] == f"{api.NAME}_STATUS_NULL_POINTER"
    assert info.ptr.status == status and info.guards_intact()
    if null != "u":
        assert np.all(np.frombuffer(u.interior(), dtype=api.real) == 0.0) and u.guards_intact()
    assert ws.interior() == before and x.unchanged() and eta_d.unchanged()
    # The next valid call works normally, as on a workspace that never saw the bad one.
    after, fresh = api.call(ws, [0.0] * 6, [0.02, 0.0, 0.1]), api.workspace()
    reference = api.call(fresh, [0.0] * 6, [0.02, 0.0, 0.1])
    assert after.status == reference.status >= 0
    assert after.u.tobytes() == reference.u.tobytes()


def test_null_info_is_allowed_and_init_and_prepare_refuse_null(api):
    ffi = api.ffi
    x, eta_d = [0.01, -0.02, 0.1, 0.3, -0.2, 0.1], [0.02, 0.0, 0.1]
    with_info = api.call(api.workspace(), x, eta_d)
    ws = api.workspace()
    u = api.guarded(f"{api.name}_real *", 3 * api.real_size)
    x_buffer, eta_d_buffer = api.reals(x), api.reals(eta_d)  # alive during the call
    status = api.step_raw(ws.ptr, x_buffer.ptr, eta_d_buffer.ptr, u.ptr, ffi.NULL)
    assert status == with_info.status >= 0
    assert u.interior() == with_info.u_buffer.interior() and u.guards_intact()
    null = api.code("NULL_POINTER")
    assert api._fn["init"](ffi.NULL) == null
    assert api._fn["prepare"](ffi.NULL) == null
