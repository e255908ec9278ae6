"""Where a campaign's runs fail (campaign.offset_failures_by_axis, campaign.failures_by_lag and
their lines in the summary): by the axis a hold ended off on, and by the band of the drawn
actuator lag, with and without the input delay."""
import pytest

from attitude_nmpc.simulation import campaign
from attitude_nmpc.simulation.campaign_report import _group_lines


def run(lag, delay, offsets=(0.0, 0.0, 0.0), failed=None):
    """A run's result as far as the breakdown reads it; failed: by its offsets unless given."""
    off = offsets is not None and max(offsets) > campaign.FAILURE_OFFSET
    return {"parameters": {"actuator_lag": lag, "input_delay": delay},
            "steady_state_offset_deg": None if offsets is None else list(offsets),
            "failed": off if failed is None else failed}


RUNS = [
    run(0.036, True, (0.2, 3.0, 1.5)),  # the first band's lower edge; off on pitch and yaw
    run(0.050, True, (0.01, 0.02, 0.03)),
    run(0.062, False, (0.0, 0.0, 1.2)),  # just below the first edge, 0.063
    run(0.063, True, (0.0, 0.0, 0.9)),  # on the edge: the second band
    run(0.100, False, None, failed=True),  # diverged before its first long hold: no offset
    run(0.144, False, (1.0, 0.0, 1.0001)),  # the upper end: the last band; roll at 1.0 holds
]


def test_the_runs_off_their_set_point_are_counted_per_axis():
    # a run off on two axes counts on both; an offset of exactly 1 deg is within
    assert campaign.offset_failures_by_axis(RUNS) == {"phi": 0, "theta": 1, "psi": 3}


def test_the_failed_runs_are_counted_per_band_of_the_drawn_lag_with_and_without_the_delay():
    bands = campaign.failures_by_lag(RUNS, (0.036, 0.144), configured=0.072)
    assert [b["lag_s"] for b in bands] == [pytest.approx([0.036 + 0.027 * k, 0.063 + 0.027 * k],
                                                         rel=1e-12) for k in range(4)]
    assert [b["ratio"] for b in bands] == [pytest.approx([0.5 + 0.375 * k, 0.875 + 0.375 * k],
                                                         rel=1e-12) for k in range(4)]
    counts = [(b["with_delay"]["failed"], b["with_delay"]["runs"],
               b["without_delay"]["failed"], b["without_delay"]["runs"]) for b in bands]
    assert counts == [(1, 2, 1, 1), (0, 1, 0, 0), (0, 0, 1, 1), (0, 0, 1, 1)]
    # every run in one band: the bands add up to the runs and to the failed runs
    assert sum(c[1] + c[3] for c in counts) == len(RUNS)
    assert sum(c[0] + c[2] for c in counts) == sum(r["failed"] for r in RUNS)


def test_without_a_modeled_lag_the_bands_have_no_ratio_and_a_single_lag_has_none():
    bands = campaign.failures_by_lag(RUNS, (0.0, 0.2))
    assert all("ratio" not in b for b in bands) and len(bands) == campaign.LAG_BINS
    assert campaign.failures_by_lag(RUNS, (0.0, 0.0)) is None  # the motor-level plant's 0,0
    assert campaign.failures_by_lag(RUNS, None) is None


def test_the_summary_says_on_which_axes_and_at_which_lags_the_runs_failed():
    a = {"runs": len(RUNS), "runs_failed": 4, "failed_runs": [0, 2, 4, 5],
         "failed_by_reason": {"diverged": 1, "limit": 0, "offset": 3},
         "offset_failed_by_axis": campaign.offset_failures_by_axis(RUNS),
         "failed_by_lag": campaign.failures_by_lag(RUNS, (0.036, 0.144), configured=0.072),
         "runs_diverged": 1, "diverged_runs": [4],
         "diverged_by_delay": {"with_delay": {"runs": 3, "diverged": 0},
                               "without_delay": {"runs": 3, "diverged": 1}},
         "actuator_lag": {"largest_without_divergence_s": 0.063, "smallest_diverged_s": 0.1,
                          "largest_ratio_without_divergence": 0.875,
                          "smallest_diverged_ratio": 0.1 / 0.072},
         "steady_state_offset_deg": None, "worst_constraint": None, "steps": 0,
         "constraint_violations": {b: {"runs": 0, "steps": 0, "max_ratio": None}
                                   for b in campaign.BOUNDED},
         "status_distribution": {}, "rms_tilt_error_deg": None, "rms_yaw_error_deg": None}
    report = {"failure": {"limit_ratio": 1.5, "offset_deg": 1.0}, "divergence_angle_deg": 45.0,
              "draws": {"configured_lag_s": 0.072, "offset_window_s": 0.5,
                        "offset_min_hold_s": 1.5}}
    lines = _group_lines(report, a)
    assert "      off on roll 0, pitch 1, yaw 3 (runs)" in lines
    table = lines[lines.index("  failed runs / runs by the true actuator lag:") + 1:][:5]
    assert table[0].split() == ["with", "the", "delay", "without"]
    assert table[1].split() == ["36.0-63.0", "ms", "(0.50-0.88x", "the", "modeled)",
                                "1", "/", "2", "1", "/", "1"]
    assert table[4].split()[-6:] == ["0", "/", "0", "1", "/", "1"]
    assert all(line == line.rstrip() for line in lines)
