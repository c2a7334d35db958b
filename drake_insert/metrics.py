"""Safety metrics from a sampled contact-force history (pure numpy)."""

from dataclasses import dataclass

import numpy as np


@dataclass
class ForceMetrics:
    max_contact_force_N: float
    time_above_5N_s: float
    longest_above_5N_s: float
    collisions_occurred: int  # separate stretches with |F| above the collision threshold


def ForceMetricsFromSamples(
    times_s: np.ndarray, forces_N: np.ndarray, collision_threshold_N: float = 2.0, high_force_N: float = 5.0
) -> ForceMetrics:
    """Metrics of |F| sampled at times_s (forces (n, 3) or (n,)); each sample stands for the
    interval until the next one."""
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
        collisions_occurred=int(np.count_nonzero(np.diff(np.concatenate([[False], magnitude > collision_threshold_N])) == 1)),
    )


def _longest_run(mask: np.ndarray, dt: np.ndarray) -> float:
    best = current = 0.0
    for on, step in zip(mask, dt):
        current = current + step if on else 0.0
        best = max(best, current)
    return float(best)
