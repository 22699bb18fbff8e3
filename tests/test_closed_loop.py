"""The closed-loop simulation (rowlib.study.closed_loop) on small cases."""

import numpy as np
import pytest

from rowlib import Camera, Crop, Guidance
from rowlib.study.closed_loop import run_drive, side_shift, step_lag_s, tracking_metrics, tractor_drift
from rowlib.twin import FieldTwin


def test_drift_is_seeded_and_without_walk_a_sinusoid():
    t = np.linspace(0, 10, 501)
    a, b = tractor_drift(t, seed=3), tractor_drift(t, seed=3)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, tractor_drift(t, seed=4))
    np.testing.assert_allclose(tractor_drift(t, walk_m_s=0.0, amplitude_m=0.05, period_s=4.0),
                               0.05 * np.sin(2 * np.pi * t / 4.0))


def test_side_shift_waits_the_delay_and_keeps_to_the_rate():
    t_frames = np.array([0.0, 0.1, 0.2])
    t_fine = np.arange(0, 101) * 0.01
    pos = side_shift(t_frames, [0.1, 0.5, 0.5], [True, False, False], t_fine, rate_m_s=0.5, delay_s=0.2)
    assert np.all(pos[t_fine < 0.2 - 1e-9] == 0.0)  # the delay
    # then 0.5 m/s up to the command, 0.1 m after 0.2 s; the frames not sent do not move it
    np.testing.assert_allclose(np.interp(0.3, t_fine, pos), 0.05, atol=1e-9)
    np.testing.assert_allclose(pos[t_fine >= 0.4 + 1e-9], 0.1)


def test_metrics_and_step_lag():
    m = tracking_metrics([0.0, 0.03, -0.01, 0.0], [0.0, 0.0, 0.0, 0.0])
    assert m["max_m"] == pytest.approx(0.03) and m["within"] == 0.75
    assert m["rms_m"] == pytest.approx(np.sqrt((0.03 ** 2 + 0.01 ** 2) / 4))
    t = np.arange(10) * 0.1
    assert step_lag_s(t, [0, 0, 0, 0, 0.2, 0.6, 1, 1, 1, 1], step_t_s=0.25, before=0, after=1) == pytest.approx(0.25)


def test_closed_loop_is_deterministic_on_a_tiny_case():
    cam = Camera.paper().resized((60, 80))
    twin = FieldTwin(cam, Crop.soybean(), weed_cover=0.05, seed=1)
    g = Guidance(cam, twin.crop, lines=10, target_ab=twin.crop_tint())
    t_fine = np.arange(40) * 0.025
    runs = []
    for _ in range(2):
        rows = tractor_drift(t_fine, amplitude_m=0.04, period_s=2.0, seed=5)
        d = twin.drive(rows[::4], 1.5, 10.0, 1.0)
        runs.append(run_drive(d, g, rows, t_fine, mask_frames=3, min_confidence=0.1))
    a, b = runs
    assert set(a.variants) == {"none", "mask", "filter", "both"}
    for name in a.variants:
        assert a.variants[name]["metrics"] == b.variants[name]["metrics"]
        assert a.variants[name]["tools_fine"].tobytes() == b.variants[name]["tools_fine"].tobytes()
    assert a.variants["none"]["metrics"] != a.variants["both"]["metrics"]


def test_step_delay_of_the_iir_filter_is_its_ramp_lag():
    from rowlib.study.closed_loop import step_delay_s
    from rowlib.temporal import OffsetFilter, iir_ramp_lag_s

    dt, alpha = 0.1, 0.3
    t = np.arange(200) * dt
    z = np.where(t >= 1.0, 0.05, 0.0)
    f = OffsetFilter(dt, model="iir", alpha=alpha, min_confidence=0.0)
    out = [f.update(v, 1.0).offset_m for v in z]
    got = step_delay_s(t, out, step_t_s=1.0, before=0.0, after=0.05)
    assert got == pytest.approx(iir_ramp_lag_s(alpha, dt), rel=1e-6)
