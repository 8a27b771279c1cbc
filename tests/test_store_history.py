"""History and ageing: a unit that ages is found, one that does not is not."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from imukit.store import CalibrationStore
from imukit.store.history import fit_line
from store_support import monthly

AGEING = 1e-3  # 0.1 % per year in the scale factor


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> CalibrationStore:
    s = CalibrationStore(tmp_path_factory.mktemp("fleet") / "s.sqlite")
    for cal in monthly(36, ageing_per_year=AGEING, seed=11):
        s.add(cal, serial="AGEING")
    for cal in monthly(36, seed=12):
        s.add(cal, serial="STEADY")
    return s


def test_history_is_one_row_per_calibration(fleet: CalibrationStore) -> None:
    h = fleet.history("AGEING")
    assert len(h) == 36 and h.values.shape == h.std.shape == (36, 12)
    assert h.names[:4] == (
        "accelerometer.m_11",
        "accelerometer.m_12",
        "accelerometer.m_13",
        "accelerometer.b_1",
    )
    assert np.all(np.diff(h.time_s) > 0)
    assert np.all(h.std > 0)
    m11, s11 = h.column("accelerometer.m_11")
    assert m11[0] == pytest.approx(1.0, abs=5 * s11[0])
    rows = h.rows()
    assert rows[3]["accelerometer.b_2_std"] == h.std[3, 7]


def test_drift_finds_the_ageing_scale_factors_and_their_rate(fleet: CalibrationStore) -> None:
    found = {d.parameter: d for d in fleet.drift("AGEING", sigma=3)}
    assert set(found) == {"accelerometer.m_11", "accelerometer.m_22", "accelerometer.m_33"}
    for d in found.values():
        # The simulated rate within 3 std of the estimate.
        assert abs(d.rate_per_year - AGEING) < 3 * d.rate_std_per_year
        assert d.relative_rate_per_year == pytest.approx(AGEING, rel=0.2)
        assert d.n == 36 and d.span_years == pytest.approx(35 / 12, rel=1e-3)


def test_drift_raises_nothing_for_a_unit_that_does_not_age(fleet: CalibrationStore) -> None:
    assert fleet.drift("STEADY", sigma=3) == []


def test_drift_refuses_a_meaningless_sigma(fleet: CalibrationStore) -> None:
    with pytest.raises(ValueError, match="sigma"):
        fleet.drift("STEADY", sigma=0)


@given(
    x=st.lists(st.floats(-10, 10), min_size=2, max_size=2),
    s=st.lists(st.floats(1e-3, 1.0), min_size=2, max_size=2),
    dt=st.floats(0.01, 10.0),
)
def test_two_calibrations_compare_change_with_combined_std(
    x: list[float], s: list[float], dt: float
) -> None:
    rate, rate_std, _ = fit_line(np.array([0.0, dt]), np.array(x), np.array(s))
    assert rate * dt == pytest.approx(x[1] - x[0], rel=1e-9, abs=1e-9)
    assert rate_std * dt == pytest.approx(math.hypot(*s), rel=1e-9)


def test_certificate_states_what_a_customer_checks(fleet: CalibrationStore, tmp_path: Path) -> None:
    e = fleet.entries("AGEING")[-1]
    html = fleet.certificate(e.id)
    assert html.startswith("<!DOCTYPE html>")
    for needle in (
        "AGEING",
        e.calibrated_at,
        e.file_sha256,
        "m_11",
        "residual RMS",
        "expanded (k = 2)",
        "Temperature range",
        "z_out = M z_in + b",
    ):
        assert needle in html
