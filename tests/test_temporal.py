"""Section 3.6's temporal filters: the mask vote, the confidence-gated offset filter, the wrapper."""

import numpy as np
import pytest

from rowlib import Crop, Guidance
from rowlib.measurement import Measurement
from rowlib.temporal import MaskAverager, OffsetFilter, TemporalGuidance, iir_ramp_lag_s


def test_temporal_guidance_names_its_parameters(cam):
    with pytest.raises(TypeError, match="guidance must be a rowlib.Guidance, got NoneType"):
        TemporalGuidance(None)
    with pytest.raises(ValueError, match="mask_frames must be an int >= 1, got mask_frames=0"):
        TemporalGuidance(Guidance(cam, Crop.maize(), target_ab=(-40.0, 40.0)), mask_frames=0)
    with pytest.raises(TypeError, match="measurement must be a real number"):
        OffsetFilter(0.1).update("0.1", 0.9)      # a string was parsed as an offset


def test_mask_vote_equals_a_hand_computed_vote():
    rng = np.random.default_rng(0)
    masks = [rng.random((6, 7)) < 0.5 for _ in range(6)]
    avg = MaskAverager(4)
    for n, m in enumerate(masks, start=1):
        got = avg.push(m)
        held = masks[max(0, n - 4):n]
        count = np.sum(held, axis=0)
        assert np.array_equal(got, 2 * count >= len(held))
        np.testing.assert_allclose(avg.mean(), count / len(held))
    assert len(avg) == 4


def test_mask_vote_of_two_of_three():
    a = np.array([[1, 1, 0, 0]], bool)
    b = np.array([[1, 0, 1, 0]], bool)
    c = np.array([[1, 0, 0, 1]], bool)
    avg = MaskAverager(3)
    avg.push(a), avg.push(b)
    assert avg.push(c).tolist() == [[True, False, False, False]]


def test_mask_averager_refuses_bad_input():
    with pytest.raises(ValueError, match="k"):
        MaskAverager(0)
    avg = MaskAverager(2)
    avg.push(np.zeros((3, 3), bool))
    with pytest.raises(ValueError, match="mask"):
        avg.push(np.zeros((3, 4), bool))
    with pytest.raises(ValueError, match="no mask"):
        MaskAverager(2).vote()


@pytest.mark.parametrize("model", ["kalman", "iir"])
def test_filter_holds_on_low_confidence(model):
    f = OffsetFilter(0.1, model=model, min_confidence=0.3)
    first = f.update(Measurement(0.05, 0.2))
    assert first.holding and first.offset_m == 0.0  # nothing accepted yet: do not move
    for z in (0.05, 0.06, 0.07):
        r = f.update(Measurement(z, 0.9))
        assert not r.holding and r.hold_s == 0.0
    held = r.offset_m
    for k in range(1, 4):
        r = f.update(Measurement(0.30, 0.1))
        assert r.holding and r.offset_m == held and r.rate_m_s == 0.0
        assert r.hold_s == pytest.approx(0.1 * k)
    r = f.update(Measurement(0.07, 0.9))
    assert not r.holding and r.hold_s == 0.0


def test_iir_lags_a_ramp_by_the_derived_lag():
    dt, alpha, rate = 0.1, 0.25, 0.04
    f = OffsetFilter(dt, model="iir", alpha=alpha, min_confidence=0.0)
    t = np.arange(200) * dt
    out = np.array([f.update(rate * ti, 1.0).offset_m for ti in t])
    lag = iir_ramp_lag_s(alpha, dt)
    assert lag == pytest.approx(0.3)
    np.testing.assert_allclose(out[-20:], rate * (t[-20:] - lag), atol=1e-9)


def test_kalman_follows_a_ramp_without_steady_lag():
    dt, rate = 0.1, 0.04
    f = OffsetFilter(dt, model="kalman", min_confidence=0.0, noise_m=0.01, accel_m2_s3=0.01)
    t = np.arange(300) * dt
    res = [f.update(rate * ti, 0.5) for ti in t]
    out = np.array([r.offset_m for r in res])
    # the constant-velocity model's error behind a ramp dies out (the IIR's stays rate * lag)
    assert np.max(np.abs(out[-50:] - rate * t[-50:])) < 1e-4
    assert res[-1].rate_m_s == pytest.approx(rate, abs=1e-3)


def test_kalman_trusts_a_confident_measurement_more():
    moves = []
    for c in (0.9, 0.3):
        f = OffsetFilter(0.1, min_confidence=0.2)
        for _ in range(20):
            f.update(0.0, 0.9)
        moves.append(f.update(0.05, c).offset_m)
    assert moves[0] > moves[1] > 0


def test_gate_and_restart_after_a_long_hold():
    f = OffsetFilter(0.1, model="iir", alpha=0.5, min_confidence=0.1, gate_m=0.05, max_hold_s=0.25)
    f.update(0.0, 0.9)
    assert f.update(0.2, 0.9).holding  # out of range
    assert f.update(0.2, 0.9).holding
    r = f.update(0.2, 0.9)  # held 0.3 s > 0.25 s: start again from the measurement
    assert not r.holding and r.offset_m == 0.2


def test_offset_filter_refuses_bad_options():
    with pytest.raises(ValueError, match="model"):
        OffsetFilter(0.1, model="median")
    with pytest.raises(ValueError, match="alpha"):
        OffsetFilter(0.1, alpha=1.5)
    with pytest.raises(ValueError, match="dt_s"):
        OffsetFilter(0.0)
    with pytest.raises(ValueError, match="confidence"):
        OffsetFilter(0.1).update(0.01)


def test_temporal_guidance_with_one_frame_is_the_method(cam):
    from tests.helpers import ground_rows

    crop = Crop.maize()
    g = Guidance(cam, crop, target_ab=(-40.0, 40.0))
    tg = TemporalGuidance(g, mask_frames=1)
    mask = ground_rows(cam, crop.row_spacing_m, 0.04, distorted=True, half_width_m=0.15)
    got = tg.measure_mask(mask)
    want = g.algorithm.measure(mask)
    assert (got.offset_m, got.confidence, got.holding) == (want.offset_m, want.confidence, False)
    # three masks: the vote of two row masks and a blank one is the row mask
    tg3 = TemporalGuidance(g, mask_frames=3)
    tg3.measure_mask(mask), tg3.measure_mask(np.zeros_like(mask))
    assert tg3.measure_mask(mask).offset_m == want.offset_m


@pytest.mark.parametrize("model", ["kalman", "iir"])
def test_offsets_beyond_a_row_spacing_from_the_last_are_outliers(model):
    f = OffsetFilter(0.1, model=model, min_confidence=0.2, row_spacing_m=0.75)
    r = f.update(49.0, 0.25)                     # before any accepted frame: 49 m from the reference position
    assert r.holding and r.offset_m == 0.0
    assert not f.update(0.10, 0.9).holding
    r = f.update(0.10 + 0.76, 0.9)               # more than a row spacing from the last filtered offset
    assert r.holding and r.offset_m == pytest.approx(0.10) and r.measured_offset_m == pytest.approx(0.86)
    r = f.update(0.10 + 0.74, 0.9)               # within one: taken
    assert not r.holding
    with pytest.raises(ValueError, match="row_spacing_m"):
        OffsetFilter(0.1, row_spacing_m=0.0)


@pytest.mark.parametrize("model", ["kalman", "iir"])
def test_the_filter_never_overflows(model):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")           # an overflow warning of numpy fails the test
        f = OffsetFilter(0.1, model=model, min_confidence=0.0)
        results = [f.update(1e308, 1.0), f.update(-1e308, 1.0), f.update(0.0, 1e-300),
                   f.update(0.05, 1.0, dt_s=1e300), f.update(1e307, 1.0, dt_s=1e-300)]
        g = OffsetFilter(0.1, model=model, min_confidence=0.1)
        results.append(g.update(0.02, 1.0))
        for _ in range(50):                      # a long hold, the uncertainty growing past any float
            results.append(g.update(0.0, 0.0, dt_s=1e200))
        results.append(g.update(0.03, 1.0))
    for r in results:
        assert np.isfinite([r.offset_m, r.rate_m_s, r.hold_s]).all()
    assert results[0].offset_m == 1e308 and results[1].holding   # a step to -1e308 would overflow: held
    assert not results[-1].holding and results[-1].offset_m == pytest.approx(0.03, abs=0.01)
