"""Scripted straight-line joint trajectories: the open-loop moves used to exercise and
benchmark the station without the SIA/OCCT loop (a centred press, free-space motion)."""

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.trajectories import PiecewisePolynomial

from drake_insert.station import SolveToolIk


def StraightLineTrajectory(
    arm_plant: MultibodyPlant,
    R_WS: RotationMatrix,
    waypoints_m: list[np.ndarray],
    speed_m_s: float,
    q_seed: np.ndarray,
    t0_s: float = 0.0,
    knot_spacing_m: float = 0.0005,
    dwell_s: float = 0.0,
) -> PiecewisePolynomial:
    """Joint trajectory through Cartesian waypoints of S along straight segments, each
    with a cosine speed profile that starts and ends at rest and peaks at speed_m_s; IK at
    knots every knot_spacing_m.

    Raises RuntimeError if a knot has no IK solution."""
    times, positions = [t0_s], [np.asarray(waypoints_m[0], float)]
    t = t0_s
    for start, end in zip(waypoints_m[:-1], waypoints_m[1:]):
        start, end = np.asarray(start, float), np.asarray(end, float)
        length = np.linalg.norm(end - start)
        duration = max(0.5 * np.pi * length / speed_m_s, 1e-3)
        n = max(int(np.ceil(length / knot_spacing_m)), 2)
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            blend = 0.5 - 0.5 * np.cos(np.pi * s)
            times.append(t + s * duration)
            positions.append(start + blend * (end - start))
        t += duration
        if dwell_s > 0:
            t += dwell_s
            times.append(t)
            positions.append(end)
    q_knots, q = [], np.asarray(q_seed, float)
    for p in positions:
        q = SolveToolIk(arm_plant, R_WS, p, q)
        if q is None:
            raise RuntimeError(f"no IK solution for the socket at {p}")
        q_knots.append(q)
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        np.array(times), np.column_stack(q_knots), np.zeros(6), np.zeros(6)
    )

