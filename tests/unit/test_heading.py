"""The set point's yaw as a heading (generator/controllers/heading.py): moved by whole turns
to within pi of the measured yaw, and kept bit for bit when it is there already."""
import math

from hypothesis import given, settings, strategies as st

from attitude_nmpc.controllers.heading import HEADING_RANGE, nearest_heading, toward_heading

YAW = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)


@given(YAW, YAW)
@settings(max_examples=300, derandomize=True, deadline=None)
def test_the_heading_is_within_half_a_turn_and_whole_turns_away(psi_d, psi):
    heading = nearest_heading(psi_d, psi)
    # Rounding: the subtraction of up to 1e4 rad in double, a few 1e-12 rad.
    assert abs(heading - psi) <= math.pi + 1e-11
    turns = (psi_d - heading) / (2.0 * math.pi)
    assert abs(turns - round(turns)) <= 1e-12 * max(1.0, abs(psi_d) + abs(psi))


@given(st.floats(min_value=-3.1, max_value=3.1), YAW)
@settings(max_examples=200, derandomize=True, deadline=None)
def test_a_set_point_within_half_a_turn_is_kept_bit_for_bit(offset, psi):
    psi_d = psi + offset
    assert nearest_heading(psi_d, psi) == psi_d


def test_the_short_way_examples():
    # From -3 rad to 3 rad the short way is -0.28 rad, not +6.
    assert math.isclose(nearest_heading(3.0, -3.0), 3.0 - 2.0 * math.pi, rel_tol=0, abs_tol=1e-15)
    assert math.isclose(nearest_heading(-0.3 + 6.0 * math.pi, 0.0), -0.3, abs_tol=1e-14)
    # Exactly half a turn away: one of the two, -pi here.
    assert nearest_heading(math.pi, 0.0) == -math.pi
    # Beyond the range (no whole turns in float) the set point stays.
    assert nearest_heading(2.0 * HEADING_RANGE, 0.0) == 2.0 * HEADING_RANGE


def test_only_the_yaw_moves():
    eta_d = [0.1, -0.2, 3.0]
    moved = toward_heading(eta_d, [0.0, 0.0, -3.0, 0.0, 0.0, 0.0])
    assert moved[0] == 0.1 and moved[1] == -0.2
    assert math.isclose(moved[2], 3.0 - 2.0 * math.pi, abs_tol=1e-15)
    assert eta_d[2] == 3.0  # a copy
