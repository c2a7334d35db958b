"""The geometric task simulator: an insertion episode without physics. An attempt succeeds
iff every pin tip lies within delta of its hole (components.feasible_offsets); the policy
proposes, the task answers, until success, give-up or max_trials attempts."""

import time
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from drake_insert.cell.components import (
    ComponentInstance,
    ComponentSpec,
    discs_intersect_batch,
    feasible_offsets,
    is_insertable,
    is_insertable_with_yaw,
    rotate_xy,
    sample_instance,
    tip_errors_m,
)
from drake_insert.cell.contact_observation import (
    AveragedWrench,
    ComponentLeverArm_m,
    ContactModelConfig,
    SimulateWrench,
    TipHeights_m,
    WindowReadings,
)
from drake_insert.scenario import Scenario
from drake_insert.systems.pim.api import AdaptationPolicy, AttemptedPose


@dataclass
class Task:
    """One component instance as the policies face it: pin-axis offsets d (num_pins, 2),
    board error e = true minus perceived board position (2,), in metres, in the perceived
    board frame, and board yaw error phi = true minus perceived yaw (rad). With phi != 0
    the true holes are at e + R(phi) p_k, so the nominal pin positions p_k are needed."""

    pin_offsets_m: np.ndarray
    board_error_m: np.ndarray
    board_yaw_rad: float = 0.0
    nominal_pin_xy_m: np.ndarray | None = None

    @classmethod
    def FromInstance(cls, instance: ComponentInstance, nominal_pin_xy_m: np.ndarray | None = None) -> "Task":
        """The perception error is perceived minus true. The perceived board frame is the
        true one moved by eps (in B) and turned by theta, so in it the true board is turned
        by phi = -theta and moved by e = -R(phi) eps (e = -eps without yaw)."""
        eps = np.asarray(instance.perception_error_m, float)
        phi = -float(instance.perception_yaw_error_rad)
        if phi == 0.0:
            return cls(np.asarray(instance.pin_offsets_m, float), -eps, 0.0, nominal_pin_xy_m)
        if nominal_pin_xy_m is None:
            raise ValueError("Task.FromInstance: an instance with a yaw error needs the nominal pin positions")
        return cls(np.asarray(instance.pin_offsets_m, float), -rotate_xy(eps, phi), phi, nominal_pin_xy_m)

    def feasible(self, xy_m: np.ndarray, delta_m: float | np.ndarray) -> bool:
        """Whether an attempt at offset xy, or at pose (x, y, theta), from the perceived
        nominal pose inserts (delta_m: one tolerance or (num_pins,) per-pin tolerances)."""
        pose = np.asarray(xy_m, float).reshape(-1)
        yaw = float(pose[2]) if len(pose) > 2 else 0.0
        if yaw == 0.0 and self.board_yaw_rad == 0.0:
            return bool(feasible_offsets(self.pin_offsets_m, self.board_error_m, pose[:2], delta_m))
        tips = self.tip_errors_m(pose)
        delta = np.asarray(delta_m, float)
        return bool(np.all(np.sum(tips * tips, axis=-1) <= delta * delta))

    def tip_errors_m(self, pose: np.ndarray) -> np.ndarray:
        """(num_pins, 2) each pin tip relative to its true hole at pose (x, y[, theta])."""
        pose = np.asarray(pose, float).reshape(-1)
        yaw = float(pose[2]) if len(pose) > 2 else 0.0
        if yaw == 0.0 and self.board_yaw_rad == 0.0:
            return cast(np.ndarray, pose[:2] + self.pin_offsets_m - self.board_error_m)
        assert self.nominal_pin_xy_m is not None, "a turned pose needs the pin positions"
        return tip_errors_m(self.nominal_pin_xy_m, self.pin_offsets_m, self.board_error_m, self.board_yaw_rad, pose[:2], yaw)

    def insertable(self, delta_m: float | np.ndarray, turn: bool = False) -> bool:
        """Whether some offset inserts: the discs of radius delta_k about minus the tip
        errors at the nominal pose have a common point. turn: some offset and yaw
        (is_insertable_with_yaw; bends can fit turned with no board yaw error too); without
        the pin positions it is the translation test."""
        if self.board_yaw_rad == 0.0 and not (turn and self.nominal_pin_xy_m is not None):
            return is_insertable(self.pin_offsets_m - self.board_error_m, delta_m)
        if turn:
            assert self.nominal_pin_xy_m is not None
            return is_insertable_with_yaw(
                self.nominal_pin_xy_m, self.pin_offsets_m, self.board_error_m, self.board_yaw_rad, delta_m
            )
        return bool(discs_intersect_batch(-self.tip_errors_m(np.zeros(2))[None], np.asarray(delta_m, float))[0])


@dataclass
class TaskResult:
    success: bool
    attempts: int  # physical insertion attempts made (a give-up is not an attempt)
    gave_up: bool
    t_comp_s: list[float] = field(default_factory=list)  # wall time of each propose()
    # The policy's P(insertable) at its last proposal (nan if it has no estimate).
    insertable_probability: float = float("nan")


@dataclass
class TaskWrenchModel:
    """The geometric simulator's contact observation: the averaged wrench of a failed
    attempt by cell.contact_observation.SimulateWrench (the model PIM conditions on)."""

    config: ContactModelConfig
    nominal_pin_xy_m: np.ndarray
    lever_arm_m: float
    delta_m: float | np.ndarray  # one tolerance or (num_pins,) per pin
    tip_height_m: np.ndarray | None = None  # (num_pins,) L_max - L_k (pegs shorter than pins)

    @classmethod
    def FromComponent(
        cls, config: ContactModelConfig, component: ComponentSpec, delta_m: float | np.ndarray
    ) -> "TaskWrenchModel":
        return cls(config, component.nominal_pin_xy_m(), ComponentLeverArm_m(component), delta_m, TipHeights_m(component))

    def wrench(self, task: "Task", xy_m: np.ndarray, rng: np.random.Generator) -> AveragedWrench | None:
        """xy_m: an offset (2,) or a pose (x, y, theta). A turned pose or board is given to
        SimulateWrench as per-pin board errors d_k - (tip error_k), at offset 0, so that its
        pins touch where their tips miss their holes and its CoP is at the pins in S."""
        pose = np.asarray(xy_m, float).reshape(-1)
        if (len(pose) > 2 and pose[2] != 0.0) or task.board_yaw_rad != 0.0:
            board_error, xy = task.pin_offsets_m - task.tip_errors_m(pose), np.zeros(2)
        else:
            board_error, xy = task.board_error_m, pose[:2]
        w = SimulateWrench(
            self.config,
            self.nominal_pin_xy_m,
            task.pin_offsets_m,
            board_error,
            xy,
            self.delta_m,
            self.lever_arm_m,
            rng,
            self.tip_height_m,
        )
        return None if w is None else AveragedWrench(w, WindowReadings(self.config), self.config.window_s)


def SampleTasks(scenario: Scenario, n: int, seed: int) -> list[Task]:
    """n tasks: defects from scenario.defects, perception errors from scenario.perception
    (explicit values in scenario.instance replace the sampled ones, as in an episode)."""
    rng = np.random.default_rng(seed)
    pins = scenario.component.nominal_pin_xy_m()
    return [
        Task.FromInstance(
            sample_instance(scenario.component, scenario.defects, scenario.perception, scenario.instance, rng), pins
        )
        for _ in range(n)
    ]


def RunTask(
    policy: AdaptationPolicy,
    task: Task,
    delta_m: float | np.ndarray,
    max_trials: int = 20,
    seed: int = 0,
    wrench_model: TaskWrenchModel | None = None,
) -> TaskResult:
    """Propose → attempt → report failure, until success, give-up or max_trials attempts.
    With a wrench model each failure is reported with its simulated wrench (noise from
    the stream (seed, 1)); without, as pass/fail only."""
    policy.reset(seed)
    rng = np.random.default_rng([seed, 1]) if wrench_model is not None else None
    t_comp_s = []
    p_ins = float("nan")
    for attempt in range(1, max_trials + 1):
        start = time.perf_counter()
        proposal = policy.propose()
        t_comp_s.append(time.perf_counter() - start)
        p_ins = float(getattr(proposal, "insertable_probability", float("nan")))
        if proposal.uninsertable:
            return TaskResult(False, attempt - 1, True, t_comp_s, p_ins)
        pose = AttemptedPose(proposal)
        if task.feasible(pose, delta_m):
            report_success = getattr(policy, "report_success", None)
            if report_success is not None:  # PIM's online prior update
                report_success(pose)
            return TaskResult(True, attempt, False, t_comp_s, p_ins)
        if wrench_model is None or rng is None:
            policy.report_failure(pose)
        else:
            policy.report_failure(pose, wrench_model.wrench(task, pose, rng))
    return TaskResult(False, max_trials, False, t_comp_s, p_ins)


def WorstPinError_m(task: Task, xy_m: np.ndarray) -> float:
    """How far the worst pin tip is from its hole centre at offset xy, or pose (x, y,
    theta) (0 if all centred)."""
    return float(np.max(np.linalg.norm(task.tip_errors_m(xy_m), axis=1)))
