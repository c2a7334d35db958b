"""Safety metrics from a sampled contact-force history (pure numpy)."""

from dataclasses import dataclass

import numpy as np


@dataclass
class ForceMetrics:
    max_contact_force_N: float
    time_above_5N_s: float
    longest_above_5N_s: float
    collisions_occurred: int  # stretches with |F| above the collision threshold, merged across gaps < merge_gap_s


def ForceMetricsFromSamples(
    times_s: np.ndarray,
    forces_N: np.ndarray,
    collision_threshold_N: float = 2.0,
    high_force_N: float = 5.0,
    merge_gap_s: float = 0.1,
) -> ForceMetrics:
    """Metrics of |F| sampled at times_s (forces (n, 3) or (n,)); each sample stands for the
    interval until the next one. One collision is one stretch above the threshold; a
    socket bouncing on the board dips below it for a few ms, so stretches closer than
    merge_gap_s count as one."""
    times_s = np.asarray(times_s, float)
    magnitude = np.asarray(forces_N, float)
    if magnitude.ndim == 2:
        magnitude = np.linalg.norm(magnitude, axis=1)
    if len(times_s) == 0:
        return ForceMetrics(0.0, 0.0, 0.0, 0)
    dt = np.diff(times_s, append=times_s[-1])
    high = magnitude > high_force_N
    return ForceMetrics(
        max_contact_force_N=float(magnitude.max()),
        time_above_5N_s=float(dt[high].sum()),
        longest_above_5N_s=_longest_run(high, dt),
        collisions_occurred=_count_stretches(times_s, magnitude > collision_threshold_N, merge_gap_s),
    )


def _count_stretches(times_s: np.ndarray, mask: np.ndarray, merge_gap_s: float) -> int:
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    count, last_end_s = 0, -np.inf
    for start, end in zip(starts, ends):
        if times_s[start] - last_end_s > merge_gap_s:
            count += 1
        last_end_s = times_s[end]
    return count


def _longest_run(mask: np.ndarray, dt: np.ndarray) -> float:
    best = current = 0.0
    for on, step in zip(mask, dt):
        current = current + step if on else 0.0
        best = max(best, current)
    return float(best)
