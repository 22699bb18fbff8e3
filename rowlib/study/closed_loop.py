"""The closed loop of section 3.6: the video twin, the measurement, its filters and a side-shift cultivator.

The paper's system (section 1): a camera fixed to the cultivator's frame, which
the tractor carries, measures the rows' position "relative to the fixed
frame"; a chassis that moves only across the travel, "capable of measuring the
position of the mobile chassis, with a closed loop digital control that takes
the deviation measurements ... as an error function", carries the tools.
So the camera sees the rows move with the tractor's drift alone, whatever the
tools do: a drive of the twin is filmed once and every controller variant runs
on the same frames.

* :func:`tractor_drift`: the rows' lateral offset seen from the tractor, a
  sinusoid plus a random walk of the lateral speed (an Ornstein-Uhlenbeck
  process, so the heading wanders smoothly), seeded.
* :func:`side_shift`: the chassis's position servo, its commanded position
  acted on ``delay_s`` later and reached at ``rate_m_s`` at most; rejected
  (holding) frames send no command, the chassis stays where it was sent.
* :func:`run_drive`: one drive through the four variants (:data:`VARIANTS`):
  no filter (the confidence gate only), mask averaging
  (:class:`rowlib.temporal.MaskAverager`), the offset filter
  (:class:`rowlib.temporal.OffsetFilter`), both.
* :func:`tracking_metrics`: RMS and largest lateral error of the tools against
  the rows, and the share of time within +-25 mm.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._validate import check_int, check_non_negative, check_positive
from ..measurement import Measurement
from ..temporal import MaskAverager, OffsetFilter

__all__ = ["VARIANTS", "TOLERANCE_M", "tractor_drift", "side_shift", "tracking_metrics", "measure_masks",
           "controller_commands", "DriveRun", "run_drive", "step_lag_s", "drift_case", "metrics_records", "step_delay_s",
           "anomaly_records"]

#: The controller variants: (name, averaged masks?, offset filter?).
VARIANTS = (("none", False, False), ("mask", True, False), ("filter", False, True), ("both", True, True))

#: Half-width of the band the tools should stay in, metres.
TOLERANCE_M = 0.025


def tractor_drift(t_s, *, amplitude_m: float = 0.05, period_s: float = 6.0, walk_m_s: float = 0.02,
                  walk_tau_s: float = 2.0, seed: int = 0) -> np.ndarray:
    """The rows' lateral offset seen from the drifting tractor at times ``t_s``, metres.

    ``amplitude_m * sin(2 pi t / period_s)`` plus the integral of a lateral
    speed that wanders as an Ornstein-Uhlenbeck process of standard
    deviation ``walk_m_s`` (m/s) and correlation time ``walk_tau_s`` (s),
    from 0 at ``t = 0``. The times must be increasing; the walk is integrated
    on them, so give a fine grid and interpolate.
    """
    t_s = np.asarray(t_s, dtype=float)
    if t_s.ndim != 1 or t_s.size < 1 or not np.all(np.isfinite(t_s)) or np.any(np.diff(t_s) <= 0):
        raise ValueError("t_s must be a 1-D array of increasing finite times")
    check_non_negative(amplitude_m, "amplitude_m")
    check_positive(period_s, "period_s")
    check_non_negative(walk_m_s, "walk_m_s")
    check_positive(walk_tau_s, "walk_tau_s")
    rng = np.random.default_rng(check_int(seed, "seed", 0))
    dt = np.diff(t_s)
    v = np.zeros(t_s.size)
    kick = rng.normal(0.0, 1.0, dt.size)
    for i, d in enumerate(dt):
        decay = math.exp(-d / walk_tau_s)
        v[i + 1] = v[i] * decay + walk_m_s * math.sqrt(1.0 - decay * decay) * kick[i]
    walk = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    return amplitude_m * np.sin(2 * math.pi * t_s / period_s) + walk


def side_shift(t_frames_s, commands_m, sends, t_fine_s, *, rate_m_s: float = 0.3, delay_s: float = 0.1,
               start_m: float = 0.0) -> np.ndarray:
    """Position of the tools on the chassis at times ``t_fine_s``, metres.

    At frame ``i`` (time ``t_frames_s[i]``) the controller sends
    ``commands_m[i]`` when ``sends[i]``; the chassis acts on it ``delay_s``
    later (measurement, transmission, valve) and moves towards its latest
    target at ``rate_m_s`` at most, on the steps of ``t_fine_s``.
    """
    rate = check_positive(rate_m_s, "rate_m_s")
    delay = check_non_negative(delay_s, "delay_s")
    t_frames_s, commands_m = np.asarray(t_frames_s, float), np.asarray(commands_m, float)
    sends = np.asarray(sends, bool)
    t_fine_s = np.asarray(t_fine_s, float)
    arrive = t_frames_s[sends] + delay
    targets = commands_m[sends]
    pos = np.empty(t_fine_s.size)
    p, target, j = float(start_m), float(start_m), 0
    prev_t = t_fine_s[0]
    for i, t in enumerate(t_fine_s):
        # over (prev_t, t] towards the target in force since prev_t, then take what arrived
        step = rate * (t - prev_t)
        p += min(max(target - p, -step), step)
        pos[i] = p
        prev_t = t
        while j < arrive.size and arrive[j] <= t + 1e-12:
            target = float(targets[j])
            j += 1
    return pos


def tracking_metrics(rows_m, tools_m, *, tolerance_m: float = TOLERANCE_M) -> dict:
    """RMS and largest |rows - tools| (metres) and the share of samples within ``tolerance_m``."""
    err = np.asarray(rows_m, float) - np.asarray(tools_m, float)
    return dict(rms_m=float(np.sqrt(np.mean(err ** 2))), max_m=float(np.max(np.abs(err))),
                within=float(np.mean(np.abs(err) <= tolerance_m)))


def measure_masks(masks, algorithm, *, mask_frames: int = 1):
    """Offset and confidence of each mask of a stream, after a ``mask_frames`` vote (:class:`MaskAverager`).

    Returns
    -------
    offset_m, confidence : (n,) float ndarray
    """
    avg = MaskAverager(mask_frames)
    out = [algorithm.measure(avg.push(m)) for m in masks]
    return np.array([m.offset_m for m in out]), np.array([m.confidence for m in out])


def controller_commands(offset_m, confidence, *, dt_s: float, min_confidence: float, offset_filter=None):
    """What the controller sends per frame: (commands_m, sends, filtered, holding).

    Without ``offset_filter`` (a dict of :class:`OffsetFilter` options) a
    frame below ``min_confidence`` is rejected and the others sent as
    measured; with one, the filter (same threshold) decides and its output
    is sent. ``filtered`` is the last value sent so far (what the tools
    are asked to be at); ``holding`` marks the rejected frames.
    """
    n = len(offset_m)
    if offset_filter is None:
        holding = np.asarray(confidence) < min_confidence
        commands = np.asarray(offset_m, float)
    else:
        f = OffsetFilter(dt_s, min_confidence=min_confidence, **offset_filter)
        res = [f.update(Measurement(float(z), float(c))) for z, c in zip(offset_m, confidence)]
        holding = np.array([r.holding for r in res])
        commands = np.array([r.offset_m for r in res])
    filtered = np.empty(n)
    last = 0.0
    for i in range(n):
        if not holding[i]:
            last = commands[i]
        filtered[i] = last
    return commands, ~holding, filtered, holding


@dataclasses.dataclass
class DriveRun:
    """One drive through the controller variants.

    Attributes
    ----------
    t_s, rows_m : (n,) ndarray
        Frame times and the rows' true offset at them.
    t_fine_s, rows_fine_m : ndarray
        The simulation's time steps and the rows' offset there.
    measured : dict
        ``mask_frames`` (1 or k) -> (offset_m, confidence) per frame.
    variants : dict
        Variant name -> dict(filtered (n,), holding (n,), tools_fine (m,), metrics).
    anomaly : (n,) str ndarray
    """

    t_s: np.ndarray
    rows_m: np.ndarray
    t_fine_s: np.ndarray
    rows_fine_m: np.ndarray
    measured: dict
    variants: dict
    anomaly: np.ndarray


def run_drive(drive, guidance, rows_fine, t_fine_s, *, mask_frames: int = 3, min_confidence: float = 0.2,
              offset_filter=None, rate_m_s: float = 0.3, delay_s: float = 0.1, tolerance_m: float = TOLERANCE_M,
              settle_s: float = 0.0, variants=VARIANTS) -> DriveRun:
    """Run the controller variants on one filmed drive.

    Parameters
    ----------
    drive : rowlib.twin.drive.TwinDrive
    guidance : rowlib.guidance.Guidance
        Segments the frames (``segment``) and measures (``algorithm.measure``).
    rows_fine, t_fine_s : (m,) array_like
        The rows' true offset on the simulation's time steps (``drive.offset_m``
        is it at the frames).
    mask_frames : int
        Masks averaged by the "mask" variants.
    min_confidence : float
        Frames below it are rejected.
    offset_filter : dict, optional
        :class:`OffsetFilter` options of the "filter" variants (default: Kalman
        with its defaults).
    rate_m_s, delay_s : float
        The side shift (:func:`side_shift`).
    settle_s : float
        The metrics leave out the first ``settle_s`` seconds.
    """
    offset_filter = {} if offset_filter is None else dict(offset_filter)
    dt = 1.0 / float(drive.params["fps"])
    masks = [guidance.segment(f) for f in drive.frames]
    measured = {1: measure_masks(masks, guidance.algorithm, mask_frames=1)}
    if any(v[1] for v in variants) and mask_frames > 1:
        measured[mask_frames] = measure_masks(masks, guidance.algorithm, mask_frames=mask_frames)
    t_fine_s = np.asarray(t_fine_s, float)
    rows_fine = np.asarray(rows_fine, float)
    keep = t_fine_s >= settle_s
    out = {}
    for name, use_mask, use_filter in variants:
        z, c = measured[mask_frames if use_mask and mask_frames > 1 else 1]
        commands, sends, filtered, holding = controller_commands(
            z, c, dt_s=dt, min_confidence=min_confidence, offset_filter=offset_filter if use_filter else None)
        tools = side_shift(drive.t_s, commands, sends, t_fine_s, rate_m_s=rate_m_s, delay_s=delay_s)
        out[name] = dict(filtered=filtered, holding=holding, tools_fine=tools,
                         metrics=tracking_metrics(rows_fine[keep], tools[keep], tolerance_m=tolerance_m)
                         | dict(rejected=float(np.mean(holding))))
    return DriveRun(t_s=drive.t_s, rows_m=drive.offset_m, t_fine_s=t_fine_s, rows_fine_m=rows_fine,
                    measured=measured, variants=out, anomaly=drive.anomaly)


def step_lag_s(t_s, response, *, step_t_s: float, before: float, after: float, level: float = 0.5) -> float:
    """Time from a step (at ``step_t_s``, from ``before`` to ``after``) until ``response`` first passes ``level`` of it.

    NaN if it never does.
    """
    t_s, response = np.asarray(t_s, float), np.asarray(response, float)
    threshold = before + level * (after - before)
    sign = 1.0 if after >= before else -1.0
    past = np.flatnonzero((t_s >= step_t_s) & (sign * (response - threshold) >= 0))
    return float(t_s[past[0]] - step_t_s) if past.size else float("nan")


def drift_case(twin, guidance, *, speed_m_s: float, fps: float, seconds: float, drift=None, substeps: int = 10,
               anomalies=(), kinematic_yaw: bool = True, index: int = 0, **run_options):
    """Film one drive of ``twin`` with the tractor drifting and run the controller variants on it.

    Parameters
    ----------
    twin : FieldTwin
    guidance : Guidance
    speed_m_s, fps, seconds : float
        The drive (:meth:`FieldTwin.drive`).
    drift : dict or callable, optional
        :func:`tractor_drift` options, or a function of time (seconds ->
        metres) giving the rows' offset seen from the tractor.
    substeps : int
        Simulation steps per frame (the side shift's time step), >= 1.
    anomalies, kinematic_yaw, index
        Passed to :meth:`FieldTwin.drive`.
    **run_options
        Passed to :func:`run_drive`.

    Returns
    -------
    drive : TwinDrive
    run : DriveRun
    """
    substeps = check_int(substeps, "substeps", 1)
    n_fine = int(round(check_positive(fps, "fps") * check_positive(seconds, "seconds"))) * substeps
    t_fine = np.arange(n_fine) / (fps * substeps)
    if callable(drift):
        rows_fine = np.array([float(drift(t)) for t in t_fine])
    else:
        rows_fine = tractor_drift(t_fine, **({} if drift is None else dict(drift)))
    drive = twin.drive(rows_fine[::substeps], speed_m_s, fps, seconds, anomalies=anomalies,
                       kinematic_yaw=kinematic_yaw, index=index)
    return drive, run_drive(drive, guidance, rows_fine, t_fine, **run_options)


def metrics_records(run: DriveRun, **labels) -> list:
    """One dict per variant of ``run``: ``labels``, the variant, its metrics in millimetres and shares."""
    out = []
    for name, v in run.variants.items():
        m = v["metrics"]
        out.append(dict(labels, variant=name, rms_mm=1e3 * m["rms_m"], max_mm=1e3 * m["max_m"],
                        within_25mm=m["within"], rejected=m["rejected"]))
    return out


def anomaly_records(run: DriveRun, **labels) -> list:
    """Per anomaly kind and variant: frames held, the measurement's error there, and how far the tools moved.

    ``tools_move_mm``: the largest distance of the tools from where they were
    when the stretch began (a controller that holds moves them little, one
    that follows the anomaly's measurements moves them by its errors);
    ``rows_move_mm``: the same for the rows (what following would ask).
    """
    out = []
    sub = len(run.t_fine_s) // len(run.t_s)
    for kind in sorted(set(run.anomaly) - {""}):
        frames = np.flatnonzero(run.anomaly == kind)
        fine = np.concatenate([np.arange(i * sub, (i + 1) * sub) for i in frames])
        start = frames[0] * sub
        z1, _ = run.measured[1]
        for name, v in run.variants.items():
            tools = v["tools_fine"]
            out.append(dict(labels, anomaly=kind, variant=name, frames=int(frames.size),
                            held=float(np.mean(v["holding"][frames])),
                            measured_error_mm=1e3 * float(np.mean(np.abs(z1[frames] - run.rows_m[frames]))),
                            tools_move_mm=1e3 * float(np.max(np.abs(tools[fine] - tools[start]))),
                            rows_move_mm=1e3 * float(np.max(np.abs(run.rows_fine_m[fine] - run.rows_fine_m[start]))),
                            tools_error_rms_mm=1e3 * float(np.sqrt(np.mean((run.rows_fine_m[fine] - tools[fine]) ** 2)))))
    return out


def step_delay_s(t_s, response, *, step_t_s: float, before: float, after: float) -> float:
    """Mean delay of a step response, seconds: the area between the step and ``response``, over the step.

    Each sample is held until the next (the response of a sampled
    controller). For a linear filter this is its lag behind a ramp: the
    first-order IIR filter gives ``dt (1 - alpha) / alpha``
    (:func:`rowlib.temporal.iir_ramp_lag_s`), a filter that overshoots can
    give less than its 50 % lag, and zero or less.
    """
    t_s, response = np.asarray(t_s, float), np.asarray(response, float)
    if after == before:
        raise ValueError("after must differ from before")
    dt = np.diff(np.append(t_s, t_s[-1] + (t_s[-1] - t_s[-2] if t_s.size > 1 else 0.0)))
    keep = t_s >= step_t_s
    return float(np.sum((1.0 - (response[keep] - before) / (after - before)) * dt[keep]))
