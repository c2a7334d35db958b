"""Real-time factor of the simulated station: free-space motion and a press of every pin on
the board surface, with hydroelastic and with point contact (`drake-insert bench --only sim
[--part NAME]`). Each factor is given twice: sim time over wall time (what this machine
gave, shared with other jobs), and sim time over the process's CPU time (what one core of
it gives when the job has it to itself)."""

import os
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_insert.cell.arm import MakeArmPlant
from drake_insert.cell.kinematics import ComputeCellPoses, StraightLineTrajectory
from drake_insert.scenario import (
    FAST_SCENARIO,
    ApplyOverride,
    LoadScenario,
    SampleComponentInstance,
    Scenario,
    ScenarioFromDict,
)
from drake_insert.stations.sim import MakeStation


def _nominal_scenario(base: Scenario, contact_model: str, overrides=()) -> Scenario:
    import yaml
    from pydrake.common.yaml import yaml_dump_typed

    data = yaml.safe_load(yaml_dump_typed(base))
    for item in (
        f"plant.contact_model={contact_model}",
        "instance.sample_defects=false",
        "instance.sample_perception_error=false",
        *overrides,
    ):
        ApplyOverride(data, item)
    return ScenarioFromDict(data)


def FreeMotionCase(scenario: Scenario, duration_s: float = 5.0):
    """The socket moving back and forth 5 cm above the board, for duration_s."""
    arm_plant, _ = MakeArmPlant(scenario.component)
    poses = ComputeCellPoses(scenario.component, scenario.board, scenario.task, SampleComponentInstance(scenario), arm_plant)
    a = poses.p_WS_start_m + [0.0, 0.0, 0.03]
    b = a + [0.05, -0.05, 0.02]
    traj = StraightLineTrajectory(
        arm_plant, poses.R_WS, [poses.p_WS_start_m, a, b, a, b, a], 0.1, poses.q_start, knot_spacing_m=0.005
    )
    return traj, duration_s, 0.0


def PressOffset_m(
    pins_xy_m: np.ndarray, pin_radii_m: np.ndarray, hole_radii_m: np.ndarray, reach_m: float, margin_m: float = 2e-4
) -> np.ndarray:
    """An xy offset (2,) within reach_m that puts every pin on solid board: on a grid of
    0.1 mm steps, the smallest offset whose least clearance between a pin and any hole
    (pins and holes share the nominal positions) is at least margin_m, else the one with
    the largest clearance."""
    steps = np.arange(-reach_m, reach_m + 1e-12, 1e-4)
    offsets = np.array([[x, y] for x in steps for y in steps])
    # (offsets, pins, holes): centre distance minus both radii.
    gap = np.linalg.norm(pins_xy_m[None, :, None, :] + offsets[:, None, None, :] - pins_xy_m[None, None, :, :], axis=-1)
    clearance = np.min(gap - pin_radii_m[None, :, None] - hole_radii_m[None, None, :], axis=(1, 2))
    best = np.flatnonzero(clearance >= min(margin_m, clearance.max() - 1e-9))
    return np.asarray(offsets[best[np.argmin(np.linalg.norm(offsets[best], axis=1))]])


def PressCase(scenario: Scenario, duration_s: float = 2.0, press_depth_m: float = 0.001):
    """All pins on the solid board surface, pressed press_depth_m below the surface by the
    position controller, for duration_s. The grid is offset half its row spacing (every
    pin lands between or beside the hole rows), a part by PressOffset_m within 3 mm.

    Returns (trajectory, total sim time, start of the timed contact phase)."""
    arm_plant, _ = MakeArmPlant(scenario.component)
    poses = ComputeCellPoses(scenario.component, scenario.board, scenario.task, SampleComponentInstance(scenario), arm_plant)
    c = scenario.component
    if c.pins or c.pegs:
        xy = PressOffset_m(c.nominal_pin_xy_m(), c.pin_radii_m(), scenario.board.hole_radii_m(c.num_pins), 0.003)
        offset = np.array([xy[0], xy[1], 0.0])
    else:
        offset = np.array([0.0, 0.5 * c.pitch_across_rows_m, 0.0])
    surface = poses.X_WB_perceived.translation() + offset
    above = surface + [0.0, 0.0, 0.0005]
    traj = StraightLineTrajectory(
        arm_plant, poses.R_WS, [poses.p_WS_start_m, above, surface - [0.0, 0.0, press_depth_m]], 0.02, poses.q_start
    )
    contact_start = traj.end_time() - 0.1
    return traj, contact_start + duration_s, contact_start


def MeasureRtf(scenario: Scenario, case, repeats: int = 3) -> dict:
    """Median real-time factor of the timed phase of a case over `repeats` fresh simulations:
    sim time per wall second, and per CPU second of this process (time.process_time), which
    other processes on a shared machine slow much less than the wall clock."""
    rtfs, cpu_rtfs, peak_forces = [], [], []
    for _ in range(repeats):
        diagram, _ = MakeStation(scenario)
        traj, end_s, timed_from_s = case(scenario)
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        diagram.GetInputPort("joint_trajectory").FixValue(context, traj)
        diagram.GetInputPort("tare_request").FixValue(context, [0.0])
        simulator.Initialize()
        simulator.AdvanceTo(timed_from_s)
        start, cpu_start = time.perf_counter(), time.process_time()
        simulator.AdvanceTo(end_s)
        rtfs.append((end_s - timed_from_s) / (time.perf_counter() - start))
        cpu_rtfs.append((end_s - timed_from_s) / max(time.process_time() - cpu_start, 1e-9))
        peak_forces.append(float(np.linalg.norm(diagram.GetOutputPort("contact_force_W").Eval(context))))
    return {
        "rtf_median": float(np.median(rtfs)),
        "rtf_all": rtfs,
        "rtf_cpu_median": float(np.median(cpu_rtfs)),
        "final_contact_force_N": float(np.median(peak_forces)),
    }


def BenchSim(scenario: Scenario | None = None, repeats: int = 3, part_overrides=()) -> dict:
    """The real-time factors of issue #2, measured side by side in one run: the scenario
    (default paper_cell.yaml) with hydroelastic and with point contact, and the fast-run
    scenario (paper_cell_point.yaml: point contact, 4 ms step, 250 Hz sensor) with the same
    part_overrides (e.g. a library part's footprint) as the scenario."""
    base = scenario or LoadScenario()
    cases = {
        "hydroelastic": _nominal_scenario(base, "hydroelastic_with_fallback"),
        "point": _nominal_scenario(base, "point"),
        "point_fast": _nominal_scenario(LoadScenario(FAST_SCENARIO, list(part_overrides)), "point"),
    }
    out: dict[str, object] = {"load_average_start": list(os.getloadavg())}
    for key, s in cases.items():
        free = MeasureRtf(s, FreeMotionCase, repeats)
        press = MeasureRtf(s, PressCase, repeats)
        out[f"rtf_free_motion_{key}"] = free["rtf_median"]
        out[f"rtf_contact_{key}"] = press["rtf_median"]
        out[f"rtf_cpu_free_motion_{key}"] = free["rtf_cpu_median"]
        out[f"rtf_cpu_contact_{key}"] = press["rtf_cpu_median"]
        out[f"press_force_N_{key}"] = press["final_contact_force_N"]
    out["repeats"] = repeats
    out["num_pins"] = base.component.num_pins
    out["load_average_end"] = list(os.getloadavg())
    return out
