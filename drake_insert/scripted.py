"""Scripted straight-line joint trajectories: the open-loop moves used to exercise and
benchmark the station without the SIA/OCCT loop (a centred press, free-space motion)."""

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.trajectories import PiecewisePolynomial

from drake_insert.arm import SOCKET_FRAME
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


def SocketPositions(arm_plant: MultibodyPlant, trajectory: PiecewisePolynomial, times_s: np.ndarray) -> np.ndarray:
    """p_WS along a joint trajectory (for checking straightness)."""
    context = arm_plant.CreateDefaultContext()
    frame = arm_plant.GetFrameByName(SOCKET_FRAME)
    out = []
    for t in times_s:
        arm_plant.SetPositions(context, trajectory.value(t).ravel())
        out.append(frame.CalcPoseInWorld(context).translation())
    return np.array(out)


def RunScriptedInsertion(scenario, seed: int | None = None) -> dict:
    """A vertical insertion at the perceived pose, open loop (no SIA/OCCT): down from the
    start pose to the insertion depth at 20 mm/s. Returns the JSON report fields."""
    import time

    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

    from drake_insert.arm import MakeArmPlant
    from drake_insert.components import tolerance_m
    from drake_insert.metrics import ForceMetricsFromSamples
    from drake_insert.station import MakeStation, SampleComponentInstance

    instance = SampleComponentInstance(scenario, seed)
    arm_plant, _ = MakeArmPlant(scenario.component)
    builder = DiagramBuilder()
    station, poses = MakeStation(scenario, instance=instance)
    builder.AddSystem(station)
    trajectory = StraightLineTrajectory(
        arm_plant, poses.R_WS, [poses.p_WS_start_m, poses.p_WS_insert_m], 0.02, poses.q_start, t0_s=0.1
    )
    tare = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(tare.get_output_port(), station.GetInputPort("tare_request"))
    period = scenario.plant.time_step
    force_log = LogVectorOutput(station.GetOutputPort("contact_force_W"), builder, period)
    state_log = LogVectorOutput(station.GetOutputPort("measured_joint_state"), builder, period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    station.GetInputPort("joint_trajectory").FixValue(station.GetMyMutableContextFromRoot(context), trajectory)
    end_s = trajectory.end_time() + 0.3
    start = time.perf_counter()
    simulator.AdvanceTo(end_s)
    wall = time.perf_counter() - start
    forces = force_log.FindLog(context)
    metrics = ForceMetricsFromSamples(forces.sample_times(), forces.data().T)
    q_final = state_log.FindLog(context).data()[:6, -1]
    context_arm = arm_plant.CreateDefaultContext()
    arm_plant.SetPositions(context_arm, q_final)
    p_final = arm_plant.GetFrameByName("socket").CalcPoseInWorld(context_arm).translation()
    p_true = poses.X_WB_true.multiply([0.0, 0.0, -scenario.task.insertion_depth_m])
    xy_error = float(np.linalg.norm((p_final - p_true)[:2]))
    reached = abs(p_final[2] - poses.p_WS_insert_m[2]) < 2e-4
    return {
        "mode": "scripted",
        "success": bool(reached and metrics.collisions_occurred == 0 and xy_error <= tolerance_m(scenario.component, scenario.board)),
        "attempts": 1,
        "collisions": metrics.collisions_occurred,
        "max_contact_force_N": metrics.max_contact_force_N,
        "time_above_5N_s": metrics.time_above_5N_s,
        "insertion_time_s": float(trajectory.end_time() - trajectory.start_time()),
        "final_xy_error_m": xy_error,
        "sim_time_s": end_s,
        "wall_time_s": wall,
        "realtime_factor": end_s / wall,
        "instance": instance.to_dict(),
    }
