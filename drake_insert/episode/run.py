"""One insertion episode: station + SIA + OCCT + adaptation policy, simulated to the end.

`BuildInsertionDiagram` wires the framework of paper Fig. 2 in a DiagramBuilder;
`RunEpisode(scenario, params, seed)` simulates it until SIA ends (DONE or FAILED) or the
sim-time limit, and returns the metrics of the JSON report and the reward of eq. (5);
with `log_path` it also writes the episode as an MCAP log of ROS 2 messages (docs/LOGS.md).
"""

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput

from drake_insert.cell.arm import MakeArmPlant
from drake_insert.cell.components import ComponentInstance, pin_tolerances_m, tolerance_m
from drake_insert.cell.kinematics import CellPoses, SocketKinematics
from drake_insert.cell.models import JOINT_NAMES
from drake_insert.episode.metrics import ForceMetricsFromSamples, PeakSensorForce_N
from drake_insert.episode.rewards import InsertionReward
from drake_insert.episode.tasks import Task, WorstPinError_m
from drake_insert.parameters import ApplyParams
from drake_insert.scenario import SampleComponentInstance, Scenario
from drake_insert.stations.sim import MakeStation
from drake_insert.systems.mcap_log import EpisodeLogWriter
from drake_insert.systems.mcap_logger import McapLogConfig, McapRecorder
from drake_insert.systems.occt.messages import TrackingState
from drake_insert.systems.occt.system import Occt
from drake_insert.systems.pim.api import AdaptationPolicy
from drake_insert.systems.pim.factory import MakePolicy
from drake_insert.systems.policy import AdaptationPolicySystem, FaultyPolicy
from drake_insert.systems.sia import CellFrame, Mode, Outcome, SafeInsertionAgent
from drake_insert.systems.viz import InsertionVisualizer


def SafeContactSpeed(scenario: Scenario, high_force_N: float = 5.0) -> float:
    """The fastest contact approach whose overshoot during the collision reaction keeps the
    force below high_force_N: the arm keeps moving for the reaction time (sensor samples,
    OCCT's poll, the controller tick and the command latency with its jitter) and each metre
    of overshoot compresses the grasp by a metre. A safety governor on OCCT's contact phase."""
    d = scenario.driver
    reaction_s = (
        d.latency_s + d.latency_jitter_s + 1.0 / d.rate_hz + 2.0 / scenario.ft_sensor.rate_hz + scenario.occt.goal_poll_period_s
    )
    margin_N = high_force_N - scenario.sia.collision_threshold_N
    return max(margin_N, 0.1) / (scenario.gripper.grasp_stiffness_N_m * reaction_s)


@dataclass
class InsertionDiagram:
    diagram: Diagram
    station: Diagram
    sia: SafeInsertionAgent
    occt: Occt
    policy: AdaptationPolicySystem
    poses: CellPoses
    instance: ComponentInstance
    arm_plant: MultibodyPlant  # the arm's kinematic model, built once per diagram (OCCT, report)
    logs: dict = field(default_factory=dict)
    cell: CellFrame | None = None  # what SIA knows of the cell (the perceived board, tolerance)


def MakeOcct(scenario: Scenario, poses: CellPoses, seed: int) -> tuple[MultibodyPlant, Occt]:
    """The arm's kinematic model and OCCT for the scenario's cell, its contact phase no
    faster than SafeContactSpeed (the episode's and InsertControl-v0's)."""
    arm_plant, _ = MakeArmPlant(scenario.component, ur10_parameters=scenario.hardware.arm_parameters())
    occt_config = dataclasses.replace(
        scenario.occt,
        contact=dataclasses.replace(
            scenario.occt.contact, max_velocity_m_s=min(scenario.occt.contact.max_velocity_m_s, SafeContactSpeed(scenario))
        ),
    )
    occt = Occt(
        arm_plant,
        occt_config,
        poses.R_WS,
        poses.q_start,
        scenario.faults.planner_infeasible_goal_id,
        seed=seed,
        # latency_model "recorded": each plan also waits for the command to reach the arm.
        command_latency_s=scenario.driver.latency_s,
    )
    return arm_plant, occt


def BuildInsertionDiagram(
    scenario: Scenario,
    seed: int | None = None,
    meshcat: Meshcat | None = None,
    policy: AdaptationPolicy | None = None,
    instance: ComponentInstance | None = None,
    station_factory=None,
) -> InsertionDiagram:
    """Station + OCCT + SIA + policy (default: scenario.policy.name), with loggers.
    station_factory(scenario, meshcat=, instance=) -> (Diagram, CellPoses) replaces the
    simulated station (e.g. the hardware station); a station `fault` output goes to SIA."""
    seed = scenario.random_seed if seed is None else seed
    instance = instance or SampleComponentInstance(scenario, seed)
    builder = DiagramBuilder()
    station, poses = (station_factory or MakeStation)(scenario, meshcat=meshcat, instance=instance)
    builder.AddNamedSystem("station", station)
    arm_plant, occt_system = MakeOcct(scenario, poses, seed)
    occt = builder.AddNamedSystem("occt", occt_system)
    cell = CellFrame(poses.X_WB_perceived, scenario.task.insertion_depth_m, tolerance_m(scenario.component, scenario.board))
    sia = builder.AddNamedSystem(
        "sia", SafeInsertionAgent(scenario.sia, cell, poses.p_WS_start_m, 1.0 / scenario.ft_sensor.rate_hz)
    )
    policy = policy or MakePolicy(scenario.policy.name, scenario, scenario.pim)
    if scenario.faults.policy_fault:
        faults = scenario.faults
        policy = FaultyPolicy(policy, faults.policy_fault, faults.policy_fault_after_failures, 1.5 * scenario.policy.timeout_s)
    policy_system = builder.AddNamedSystem(
        "policy", AdaptationPolicySystem(policy, seed, scenario.policy.period_s, scenario.policy.timeout_s)
    )
    builder.Connect(station.GetOutputPort("measured_joint_state"), occt.GetInputPort("measured_joint_state"))
    builder.Connect(occt.GetOutputPort("joint_trajectory"), station.GetInputPort("joint_trajectory"))
    builder.Connect(sia.GetOutputPort("goal"), occt.GetInputPort("goal"))
    builder.Connect(occt.GetOutputPort("status"), sia.GetInputPort("occt_status"))
    builder.Connect(station.GetOutputPort("tared_wrench"), sia.GetInputPort("tared_wrench"))
    builder.Connect(station.GetOutputPort("tool_pose"), sia.GetInputPort("tool_pose"))
    builder.Connect(sia.GetOutputPort("tare_request"), station.GetInputPort("tare_request"))
    builder.Connect(sia.GetOutputPort("failed_attempt"), policy_system.GetInputPort("failed_attempt"))
    builder.Connect(sia.GetOutputPort("inserted"), policy_system.GetInputPort("inserted"))
    builder.Connect(policy_system.GetOutputPort("proposal"), sia.GetInputPort("proposal"))
    if station.HasOutputPort("fault"):
        builder.Connect(station.GetOutputPort("fault"), sia.GetInputPort("fault"))
    if meshcat is not None:
        viz = builder.AddNamedSystem(
            "insertion_visualizer",
            InsertionVisualizer(
                meshcat,
                poses.X_WB_perceived,
                scenario.component.nominal_pin_xy_m(),
                pin_tolerances_m(scenario.component, scenario.board),
            ),
        )
        builder.Connect(sia.GetOutputPort("mode"), viz.GetInputPort("mode"))
        builder.Connect(occt.GetOutputPort("cartesian_trajectory"), viz.GetInputPort("cartesian_trajectory"))
        builder.Connect(policy_system.GetOutputPort("proposal"), viz.GetInputPort("proposal"))
        builder.Connect(policy_system.GetOutputPort("belief"), viz.GetInputPort("belief"))
    period = scenario.episode.log_period_s
    logs = {
        "contact_force_W": LogVectorOutput(station.GetOutputPort("contact_force_W"), builder, period),
        "measured_joint_state": LogVectorOutput(station.GetOutputPort("measured_joint_state"), builder, period),
        "tared_wrench": LogVectorOutput(station.GetOutputPort("tared_wrench"), builder, period),
        "mode": LogVectorOutput(sia.GetOutputPort("mode"), builder, period),
    }
    diagram = builder.Build()
    diagram.set_name("insertion")
    return InsertionDiagram(diagram, station, sia, occt, policy_system, poses, instance, arm_plant, logs, cell)


@dataclass
class EpisodeResult:
    report: dict  # the JSON report (issue #2 keys plus reward and the records)
    times_s: np.ndarray
    contact_force_W: np.ndarray  # (n, 3)
    tared_wrench: np.ndarray  # (n, 6)
    p_WS_m: np.ndarray  # (n, 3) measured socket position
    mode: np.ndarray  # (n,) SIA mode
    timeline: list  # [(t, Mode)]
    poses: CellPoses
    instance: ComponentInstance
    # The policy after the episode: told of the insertion if there was one (PIM's online
    # prior update); RunEpisode(..., policy=result.policy) carries it to the next task.
    policy: AdaptationPolicy | None = None


def RunEpisode(
    scenario: Scenario,
    params: dict | None = None,
    seed: int | None = None,
    meshcat: Meshcat | None = None,
    policy: AdaptationPolicy | None = None,
    instance: ComponentInstance | None = None,
    station_factory=None,
    target_realtime_rate: float | None = None,
    log_path: str | Path | None = None,
    log_wall_clock: bool = False,
) -> EpisodeResult:
    """Simulates one episode to SIA's end (or the sim-time limit) and reports it. On the
    robot (station_factory = the hardware station) target_realtime_rate must be 1.
    log_path: also write the episode as an MCAP log there (closed on every exit path)."""
    scenario = ApplyParams(scenario, params)
    built = BuildInsertionDiagram(scenario, seed, meshcat, policy, instance, station_factory)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    recorder = MakeRecorder(built, log_path, log_wall_clock, scenario.log) if log_path is not None else None
    ended = EpisodeEnded(built, context)

    def monitor(root_context):
        if recorder is not None:
            recorder.Record(root_context)
        # The episode ends once SIA has ended it and the arm is at rest (a failure lifts first).
        outcome = ended()
        return EventStatus.ReachedTermination(built.sia, outcome) if outcome else EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    if meshcat is not None:
        simulator.set_target_realtime_rate(1.0)
    if target_realtime_rate is not None:
        simulator.set_target_realtime_rate(target_realtime_rate)
    report, error = None, "the episode did not end"
    try:
        start = time.perf_counter()
        simulator.Initialize()
        simulator.AdvanceTo(scenario.episode.max_sim_time_s)
        wall_s = time.perf_counter() - start
        if meshcat is not None:  # the final frame: the episode stops between periodic draws
            built.diagram.ForcedPublish(context)
        result = ReportEpisode(scenario, built, context, wall_s)
        report = result.report
        return result
    except BaseException as e:
        error = f"{type(e).__name__}: {e}"
        raise
    finally:
        if recorder is not None:  # every exit path leaves a closed, readable log
            recorder.Close(context, report, "" if report is not None else error)


def MakeRecorder(
    built: InsertionDiagram, log_path: str | Path, wall_clock: bool = False, config: McapLogConfig | None = None
) -> McapRecorder:
    """An MCAP recorder of the diagram's episode into log_path (wall_clock: publish times
    from the computer's clock, for a robot run)."""
    assert built.cell is not None, "BuildInsertionDiagram sets the cell"
    writer = EpisodeLogWriter(log_path, JOINT_NAMES, wall_clock=wall_clock)
    sinks = {name: built.logs[name] for name in ("tared_wrench", "contact_force_W", "measured_joint_state")}
    kinematics = SocketKinematics(built.arm_plant)
    return McapRecorder(writer, sinks, built.sia, built.policy, built.cell, built.poses.R_WS, kinematics.X_WS, config)


def EpisodeEnded(built: InsertionDiagram, root_context):
    """A function of no arguments that returns SIA's outcome once the episode is over (SIA
    ended it and OCCT no longer tracks: a failure lifts first; or SIA ended it and the
    station latched a fault: the robot was stopped and moves no more; and the policy has
    been told of an insertion, within one policy period), else ""."""
    sia_context = built.sia.GetMyContextFromRoot(root_context)
    policy_context = built.policy.GetMyContextFromRoot(root_context)
    occt_context = built.occt.GetMyContextFromRoot(root_context)
    station_context = built.station.GetMyContextFromRoot(root_context)
    episode, status = built.sia.GetOutputPort("episode"), built.occt.GetOutputPort("status")
    fault = built.station.GetOutputPort("fault") if built.station.HasOutputPort("fault") else None

    def ended() -> str:
        stats = episode.Eval(sia_context)
        if stats.outcome == Outcome.RUNNING or built.policy.success_pending(policy_context):
            return ""
        if status.Eval(occt_context).state != TrackingState.TRACKING or (fault is not None and fault.Eval(station_context)):
            return stats.outcome
        return ""

    return ended


def ReportEpisode(scenario: Scenario, built: InsertionDiagram, context, wall_s: float) -> EpisodeResult:
    """The episode's report and records, from the diagram's context once it has stopped."""
    stats = built.sia.GetOutputPort("episode").Eval(built.sia.GetMyContextFromRoot(context))
    logs = {name: log.FindLog(context) for name, log in built.logs.items()}
    times = logs["contact_force_W"].sample_times()
    forces = logs["contact_force_W"].data().T
    p_WS = SocketKinematics(built.arm_plant).p_WS_m(logs["measured_joint_state"].data()[:6].T)
    mode = logs["mode"].data()[0]
    sim_time_s = context.get_time()
    force = ForceMetricsFromSamples(times, forces, scenario.sia.collision_threshold_N, detected_times_s=stats.collision_times_s)
    outcome = stats.outcome if stats.outcome != Outcome.RUNNING else Outcome.FAILED
    reason = stats.reason if stats.outcome != Outcome.RUNNING else "sim_time_limit"
    # Final XY error: the largest horizontal distance of a pin tip from its true hole centre
    # (at the last attempt's commanded yaw, which OCCT reaches within occt.reached_yaw_tolerance_rad).
    task = Task.FromInstance(built.instance, scenario.component.nominal_pin_xy_m())
    p_B = built.poses.X_WB_perceived.inverse().multiply(p_WS[-1]) if len(p_WS) else np.zeros(3)
    yaw = stats.attempted_yaw_rad[-1] if stats.attempted_yaw_rad else 0.0
    final_xy_error = WorstPinError_m(task, p_B[:2] if yaw == 0.0 else np.array([p_B[0], p_B[1], yaw]))
    # The measured yaw of S about its axis from the perceived board's orientation at the end.
    q_last = logs["measured_joint_state"].data()[:6, -1] if len(times) else built.poses.q_start
    R = built.poses.R_WS.matrix().T @ SocketKinematics(built.arm_plant).X_WS(q_last).rotation().matrix()
    final_yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    infeasible = reason.startswith("infeasible")
    failed = outcome != Outcome.SUCCESS
    # Eq. (5)'s F is the sensor's, as on the robot: the tared F/T reading carries the
    # tool's inertia and the controller's transients, not only the pin-board force.
    sensor_force_N = PeakSensorForce_N(logs["tared_wrench"].data().T)
    reward = InsertionReward(stats.t_insert_s, stats.collisions, sensor_force_N, infeasible, failed)
    timeline = [(float(t), Mode(m).name) for t, m in stats.timeline]
    report = {
        "success": not failed,
        "outcome": outcome,
        "reason": reason,
        "attempts": stats.attempts,
        "collisions": stats.collisions,
        "collisions_occurred": force.collisions_occurred,
        "collisions_undetected": force.collisions_undetected,
        "collisions_unalarmed_within_tolerance": force.collisions_unalarmed_within_tolerance,
        "unalarmed_stretches": force.unalarmed_stretches,
        "max_contact_force_N": force.max_contact_force_N,
        "max_sensor_force_N": sensor_force_N,
        "time_above_5N_s": force.time_above_5N_s,
        "longest_above_5N_s": force.longest_above_5N_s,
        "max_tare_residual_N": stats.max_tare_residual_N,
        "insertion_time_s": stats.t_insert_s,
        "final_xy_error_m": final_xy_error,
        "final_yaw_rad": final_yaw,
        "max_horizontal_tracking_error_m": _MaxHorizontalDeviation(times, p_WS, mode),
        "reward": reward,
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_s,
        "realtime_factor": sim_time_s / wall_s if wall_s > 0 else float("inf"),
        "policy": scenario.policy.name,
        "faults_injected": InjectedFaults(scenario),
        "timeline": timeline,
        "attempted_xy_m": stats.attempted_xy_m,
        "attempted_yaw_rad": stats.attempted_yaw_rad,
        "collision_times_s": stats.collision_times_s,
        "instance": built.instance.to_dict(),
    }
    policy = built.policy.policy(built.policy.GetMyContextFromRoot(context))
    return EpisodeResult(
        report,
        times,
        forces,
        logs["tared_wrench"].data().T,
        p_WS,
        mode,
        list(stats.timeline),
        built.poses,
        built.instance,
        policy,
    )


def InjectedFaults(scenario: Scenario) -> list[str]:
    """The faults a scenario injects, by name (empty for a nominal cell)."""
    faults, f, d = [], scenario.ft_sensor, scenario.driver
    if d.latency_s > 0.008 or d.latency_jitter_s > 0:
        faults.append(f"command_latency {d.latency_s:.3f}+U(0,{d.latency_jitter_s:.3f}) s")
    if any(b != 0.0 for b in f.bias_N):
        faults.append(f"ft_bias {list(f.bias_N)} N")
    if f.noise_std_N > 0:
        faults.append(f"ft_noise {f.noise_std_N} N")
    if f.dropout_probability > 0:
        faults.append(f"ft_dropout {f.dropout_probability}")
    if scenario.faults.planner_infeasible_goal_id >= 0:
        faults.append(f"planner_infeasible goal {scenario.faults.planner_infeasible_goal_id}")
    if scenario.faults.policy_fault:
        faults.append(f"policy_{scenario.faults.policy_fault} after {scenario.faults.policy_fault_after_failures} failures")
    if scenario.faults.ft_nonfinite_after_s >= 0:
        faults.append(f"ft_nonfinite after {scenario.faults.ft_nonfinite_after_s:g} s")
    return faults


def HorizontalDeviation_m(p_WS: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """Per sample: the horizontal distance of the socket from the vertical line it started
    its INSERT stint on (the vertical moves of Fig. 4); NaN outside INSERT."""
    deviation = np.full(len(p_WS), np.nan)
    inserting = np.asarray(mode) == int(Mode.INSERT)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], inserting.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):
        segment = p_WS[start:stop, :2]
        deviation[start:stop] = np.linalg.norm(segment - segment[0], axis=1)
    return deviation


def _MaxHorizontalDeviation(times_s: np.ndarray, p_WS: np.ndarray, mode: np.ndarray) -> float:
    """Largest horizontal deviation of the socket during INSERT (0 without an INSERT)."""
    deviation = HorizontalDeviation_m(p_WS, mode)
    return float(np.nanmax(deviation)) if np.any(np.isfinite(deviation)) else 0.0
