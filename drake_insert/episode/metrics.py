"""Safety metrics from a sampled contact-force history (pure numpy)."""

from dataclasses import dataclass, field

import numpy as np

# How far above SIA's threshold the pin-board force must go for a missed alarm to count as an
# undetected collision. The F/T sensor reads the force at its weld, through the compliant
# grasp and the socket's and tool's inertia, not the pin-board force itself: while aligning
# and inserting the two differ by 0.01-0.07 N on the fast cell (tools/sensor_contact_gap.py,
# docs/SAFETY.md), so no sensor there can tell a contact 0.02 N above a 2 N threshold from
# one 0.02 N below it. 0.1 N is above that gap and still counts a 2.1 N contact SIA missed.
DETECTION_TOLERANCE_N = 0.1


@dataclass
class ForceMetrics:
    max_contact_force_N: float
    time_above_5N_s: float
    longest_above_5N_s: float
    collisions_occurred: int  # stretches with |F| above the collision threshold, merged across gaps < merge_gap_s
    # Of those, the stretches with no detection from detected_times_s in [start - merge_gap_s, end]
    # whose peak is more than detection_tolerance_N above the threshold.
    collisions_undetected: int = 0
    # The stretches with no detection that peak within the tolerance above the threshold.
    collisions_unalarmed_within_tolerance: int = 0
    # Every stretch with no detection: {start_s, end_s, peak_N} (what a reader needs to judge it).
    unalarmed_stretches: list = field(default_factory=list)


def ForceMetricsFromSamples(
    times_s: np.ndarray,
    forces_N: np.ndarray,
    collision_threshold_N: float = 2.0,
    high_force_N: float = 5.0,
    merge_gap_s: float = 0.1,
    detected_times_s=(),
    detection_tolerance_N: float = DETECTION_TOLERANCE_N,
) -> ForceMetrics:
    """Metrics of |F| sampled at times_s (forces (n, 3) or (n,)); each sample stands for the
    interval until the next one. One collision is one stretch above the threshold; a
    socket bouncing on the board dips below it for a few ms, so stretches closer than
    merge_gap_s count as one. A stretch is detected when one of detected_times_s (SIA's
    collision alarms) falls inside it or at most merge_gap_s before it (a biased sensor
    can alarm before the true force crosses the threshold; the lift then starts within
    ~10 ms, while the pins may still touch). A stretch with no detection is an undetected
    collision when its peak is more than detection_tolerance_N above the threshold
    (DETECTION_TOLERANCE_N: what a sensor at the weld cannot resolve); the others are
    counted apart, and every one is listed."""
    times_s = np.asarray(times_s, float)
    magnitude = np.asarray(forces_N, float)
    if magnitude.ndim == 2:
        magnitude = np.linalg.norm(magnitude, axis=1)
    if len(times_s) == 0:
        return ForceMetrics(0.0, 0.0, 0.0, 0, 0, 0, [])
    dt = np.diff(times_s, append=times_s[-1])
    high = magnitude > high_force_N
    stretches = _stretches(times_s, magnitude > collision_threshold_N, merge_gap_s)
    detected = np.asarray(detected_times_s, float)
    unalarmed = [
        {
            "start_s": start_s,
            "end_s": end_s,
            "peak_N": float(magnitude[(times_s >= start_s) & (times_s <= end_s)].max()),
        }
        for start_s, end_s in stretches
        if not np.any((detected >= start_s - merge_gap_s) & (detected <= end_s))
    ]
    return ForceMetrics(
        max_contact_force_N=float(magnitude.max()),
        time_above_5N_s=float(dt[high].sum()),
        longest_above_5N_s=_longest_run(high, dt),
        collisions_occurred=len(stretches),
        collisions_undetected=sum(s["peak_N"] > collision_threshold_N + detection_tolerance_N for s in unalarmed),
        collisions_unalarmed_within_tolerance=sum(
            s["peak_N"] <= collision_threshold_N + detection_tolerance_N for s in unalarmed
        ),
        unalarmed_stretches=unalarmed,
    )


def PeakSensorForce_N(tared_wrench: np.ndarray) -> float:
    """Peak magnitude of the tared F/T force over the samples (n, 6) [f; τ]: what the
    robot measures, i.e. the contact force plus the tool's inertial load and the
    controller's transients (0 for no samples)."""
    wrench = np.asarray(tared_wrench, float).reshape(-1, 6)
    return float(np.linalg.norm(wrench[:, :3], axis=1).max()) if len(wrench) else 0.0


def _stretches(times_s: np.ndarray, mask: np.ndarray, merge_gap_s: float) -> list[tuple[float, float]]:
    """[(start, end)] in s of the runs of mask, runs closer than merge_gap_s merged."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    merged: list[tuple[float, float]] = []
    for start, end in zip(starts, ends):
        if merged and times_s[start] - merged[-1][1] <= merge_gap_s:
            merged[-1] = (merged[-1][0], float(times_s[end]))
        else:
            merged.append((float(times_s[start]), float(times_s[end])))
    return merged


def _longest_run(mask: np.ndarray, dt: np.ndarray) -> float:
    best = current = 0.0
    for on, step in zip(mask, dt):
        current = current + step if on else 0.0
        best = max(best, current)
    return float(best)
