"""The geometric task simulator: an insertion episode without physics. An attempt succeeds
iff every pin tip lies within delta of its hole (components.feasible_offsets); the policy
proposes, the task answers, until success, give-up or max_trials attempts."""

import time
from dataclasses import dataclass, field

import numpy as np

from drake_insert.cell.components import (
    ComponentInstance,
    ComponentSpec,
    feasible_offsets,
    is_insertable,
    sample_instance,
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
from drake_insert.systems.pim.api import AdaptationPolicy


@dataclass
class Task:
    """One component instance as the policies face it: pin-axis offsets d (num_pins, 2) and
    board error e = true minus perceived board position (2,), in metres."""

    pin_offsets_m: np.ndarray
    board_error_m: np.ndarray

    @classmethod
    def FromInstance(cls, instance: ComponentInstance) -> "Task":
        """The perception error is perceived minus true, so the board error is its negative."""
        return cls(np.asarray(instance.pin_offsets_m, float), -np.asarray(instance.perception_error_m, float))

    def feasible(self, xy_m: np.ndarray, delta_m: float | np.ndarray) -> bool:
        """Whether an attempt at offset xy (from the perceived nominal pose) inserts
        (delta_m: one tolerance or (num_pins,) per-pin tolerances)."""
        return bool(feasible_offsets(self.pin_offsets_m, self.board_error_m, xy_m, delta_m))

    def insertable(self, delta_m: float | np.ndarray) -> bool:
        """Whether some offset inserts: the discs of radius delta_k about the tip
        offsets relative to the true holes, -(d_k - e), have a common point."""
        return is_insertable(self.pin_offsets_m - self.board_error_m, delta_m)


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
        w = SimulateWrench(
            self.config,
            self.nominal_pin_xy_m,
            task.pin_offsets_m,
            task.board_error_m,
            xy_m,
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
    return [
        Task.FromInstance(sample_instance(scenario.component, scenario.defects, scenario.perception, scenario.instance, rng))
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
        if task.feasible(proposal.xy_m, delta_m):
            report_success = getattr(policy, "report_success", None)
            if report_success is not None:  # PIM's online prior update
                report_success(np.asarray(proposal.xy_m, float))
            return TaskResult(True, attempt, False, t_comp_s, p_ins)
        if wrench_model is None or rng is None:
            policy.report_failure(proposal.xy_m)
        else:
            policy.report_failure(proposal.xy_m, wrench_model.wrench(task, proposal.xy_m, rng))
    return TaskResult(False, max_trials, False, t_comp_s, p_ins)


def WorstPinError_m(task: Task, xy_m: np.ndarray) -> float:
    """How far the worst pin tip is from its hole centre at offset xy (0 if all centred)."""
    tips = xy_m + task.pin_offsets_m - task.board_error_m
    return float(np.max(np.linalg.norm(tips, axis=1)))
