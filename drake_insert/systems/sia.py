"""SIA, the safe insertion agent (paper Sec. IV-A, Fig. 3): align above the pose, insert,
lift on collision and let the policy correct the pose, retry, release.

`SiaLogic` is the state machine as pure functions of (memory, observation, time);
`SafeInsertionAgent` is the LeafSystem around it. The force is checked at every F/T
sample (a collision is reacted to within one sample); everything else is decided every
decision period (10 Hz in the paper). Outputs are copies of state.
"""

import dataclasses
import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_insert.common.validation import Check, CheckFinite
from drake_insert.systems.occt.config import Phase
from drake_insert.systems.occt.messages import CartesianGoal, OcctStatus, TrackingState
from drake_insert.systems.policy import FailedAttempt, InsertedAttempt, ProposalMessage


class Outcome(enum.StrEnum):
    """How an episode ends (RUNNING until SIA ends it)."""

    RUNNING = "running"
    SUCCESS = "success"
    FAILED = "failed"


class Mode(enum.IntEnum):
    INIT = 0
    ALIGN = 1
    INSERT = 2
    SAFE = 3
    RELEASE = 4
    DONE = 5
    FAILED = 6


# Fig. 3's transitions; anything else in a timeline is a bug.
ALLOWED_TRANSITIONS = {
    (Mode.INIT, Mode.ALIGN),
    (Mode.INIT, Mode.FAILED),
    (Mode.ALIGN, Mode.INSERT),
    (Mode.ALIGN, Mode.SAFE),
    (Mode.ALIGN, Mode.FAILED),
    (Mode.INSERT, Mode.SAFE),
    (Mode.INSERT, Mode.RELEASE),
    (Mode.INSERT, Mode.FAILED),
    (Mode.SAFE, Mode.ALIGN),
    (Mode.SAFE, Mode.FAILED),
    (Mode.RELEASE, Mode.DONE),
    (Mode.RELEASE, Mode.FAILED),  # a station fault (hardware) can end any mode
}


# SIA's reason when the F/T sensor reads NaN or infinity (never treated as "no collision").
NONFINITE_FT_REASON = "fault: non-finite F/T reading"

# The alarm stays below the 5 N that issue #9 allows for at most 50 ms (and far below its
# 20 N peak limit): with an alarm above 5 N the force would be above 5 N all the time it
# takes to rise to the alarm.
MAX_COLLISION_THRESHOLD_N = 5.0


@dataclass
class SiaConfig:
    """SIA settings. alignment_offset_m is Table I's Δz (default 0.015, range [0.005, 0.025])."""

    alignment_offset_m: float = 0.015
    collision_threshold_N: float = 2.0
    max_failures: int = 20
    # Extra height above the alignment pose when lifting after a collision (0: back to x_a).
    lift_height_m: float = 0.0
    decision_period_s: float = 0.1
    release_time_s: float = 0.2
    # The insertion depth counts as reached within this distance in z.
    depth_tolerance_m: float = 0.0002
    # INSERT runs two sub-goals: down to this height above the board (OCCT phase "insert"),
    # then slowly to x̂* (phase "contact"), where the pins meet the board.
    approach_clearance_m: float = 0.001
    # The wrench reported with a failure is the mean of the readings from the alarm until
    # the lift unloads the contact (the force below this fraction of the threshold) or
    # this long after the alarm, whichever comes first.
    wrench_window_s: float = 0.1
    wrench_end_fraction: float = 0.5

    def Validate(self, path: str = "sia") -> None:
        CheckFinite(self, path)
        Check(0 < self.alignment_offset_m <= 0.1, f"{path}.alignment_offset_m", self.alignment_offset_m, "in (0, 0.1] m")
        # Below the 5 N high-force level (see MAX_COLLISION_THRESHOLD_N).
        Check(
            0 < self.collision_threshold_N < MAX_COLLISION_THRESHOLD_N,
            f"{path}.collision_threshold_N",
            self.collision_threshold_N,
            f"in (0, {MAX_COLLISION_THRESHOLD_N:g}) N",
        )
        Check(1 <= self.max_failures <= 1000, f"{path}.max_failures", self.max_failures, "an integer in [1, 1000]")
        Check(0 <= self.lift_height_m <= 0.1, f"{path}.lift_height_m", self.lift_height_m, "in [0, 0.1] m")
        Check(1e-3 <= self.decision_period_s <= 1.0, f"{path}.decision_period_s", self.decision_period_s, "in [0.001, 1] s")
        Check(0 <= self.release_time_s <= 10, f"{path}.release_time_s", self.release_time_s, "in [0, 10] s")
        Check(0 < self.depth_tolerance_m <= 0.005, f"{path}.depth_tolerance_m", self.depth_tolerance_m, "in (0, 0.005] m")
        Check(0 <= self.approach_clearance_m <= 0.05, f"{path}.approach_clearance_m", self.approach_clearance_m, "in [0, 0.05] m")
        Check(0 < self.wrench_window_s <= 1.0, f"{path}.wrench_window_s", self.wrench_window_s, "in (0, 1] s")
        Check(0 < self.wrench_end_fraction <= 1.0, f"{path}.wrench_end_fraction", self.wrench_end_fraction, "in (0, 1]")


@dataclass(frozen=True)
class CellFrame:
    """What SIA knows of the cell: where the perceived board is, how deep to insert, and
    the XY tolerance for success."""

    X_WB_perceived: RigidTransform
    insertion_depth_m: float
    xy_tolerance_m: float

    def insertion_pose(self, xy_m: np.ndarray) -> np.ndarray:
        """x̂*: p_WS for a socket offset xy (board plane, from the perceived nominal pose)."""
        return cast(np.ndarray, self.X_WB_perceived.multiply(np.array([xy_m[0], xy_m[1], -self.insertion_depth_m])))


@dataclass
class Observation:
    """One look at the inputs a decision needs (the force is checked at every sample)."""

    p_WS_m: np.ndarray
    occt: OcctStatus
    proposal: ProposalMessage


@dataclass
class EpisodeStats:
    """What SIA broadcasts: the outcome so far and the record of the episode."""

    outcome: Outcome = Outcome.RUNNING
    reason: str = ""  # why it failed: max_failures, uninsertable, infeasible: ..., fault: ...
    attempts: int = 0  # insertion attempts started (INSERT entries)
    collisions: int = 0  # collisions detected
    t_insert_s: float = 0.0  # time in INSERT for the final goal
    timeline: list[tuple[float, Mode]] = field(default_factory=list)  # [(t_s, Mode)]
    attempted_xy_m: list[list[float]] = field(default_factory=list)  # offsets tried, in order
    attempted_yaw_rad: list[float] = field(default_factory=list)  # their yaws (0: not turned)
    collision_times_s: list[float] = field(default_factory=list)  # detection times
    # Largest reading left after a tare, at rest in free air (N): a healthy sensor's is ~0.
    max_tare_residual_N: float = 0.0
    success_probabilities: list[float] = field(default_factory=list)  # policy's estimate per attempt


@dataclass
class Memory:
    """SIA's whole state."""

    mode: Mode = Mode.INIT
    goal: CartesianGoal | None = None
    xy_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    yaw_rad: float = 0.0  # the attempt's yaw (the policy's), carried by each of its goals
    proposal_used: int = -1
    failed: FailedAttempt = field(default_factory=FailedAttempt)
    tare_requests: int = 0
    force_zero_N: np.ndarray = field(default_factory=lambda: np.zeros(3))  # see SiaLogic.check_force
    force_zero_due_s: float = math.inf  # when to take force_zero_N (after a tare)
    wrench_zero: np.ndarray = field(default_factory=lambda: np.zeros(6))  # the same zero, all 6 axes
    wrench_sum: np.ndarray = field(default_factory=lambda: np.zeros(6))  # while averaging a failure's wrench
    wrench_until_s: float = math.inf  # the averaging window's end (inf: not averaging)
    mode_entered_s: float = 0.0
    next_decision_s: float = 0.0
    stats: EpisodeStats = field(default_factory=EpisodeStats)

    def __deepcopy__(self, memo: dict[int, Any]) -> "Memory":
        # SiaLogic never mutates a Memory it is given (it returns copies), so contexts may share it.
        return self


class SiaLogic:
    """The state machine of Fig. 3 as pure functions that return a new Memory."""

    def __init__(self, config: SiaConfig, cell: CellFrame, force_period_s: float = 0.002):
        # The collision check is armed with a finite threshold, or SIA refuses to start.
        config.Validate("sia")
        Check(math.isfinite(force_period_s) and 0 < force_period_s <= 1.0, "sia.force_period_s", force_period_s, "in (0, 1] s")
        self.config = config
        self.cell = cell
        # The first reading after a tare took effect: the sensor tares at its next sample
        # and SIA sees that sample one period later. The arm is still at rest then (its
        # next goal reaches the joints after OCCT's poll and the driver's latency).
        self.zero_delay_s = 2.0 * force_period_s
        self.force_period_s = force_period_s

    def alignment_pose(self, xy_m: np.ndarray) -> np.ndarray:
        return cast(np.ndarray, self.cell.insertion_pose(xy_m) + np.array([0.0, 0.0, self.config.alignment_offset_m]))

    def approach_pose(self, xy_m: np.ndarray) -> np.ndarray:
        """The first INSERT sub-goal: just above the board, where the slow contact move starts."""
        height = min(self.cell.insertion_depth_m + self.config.approach_clearance_m, self.config.alignment_offset_m)
        return cast(np.ndarray, self.cell.insertion_pose(xy_m) + np.array([0.0, 0.0, height]))

    def check_fault(self, memory: Memory, fault: str, t: float) -> Memory:
        """At every sensor sample: a station fault (the robot was stopped) ends the episode
        with no further goal."""
        if not fault or memory.mode in (Mode.DONE, Mode.FAILED):
            return memory
        return self._fail(memory, t, f"fault: {fault}")

    def check_force(self, memory: Memory, f_N: np.ndarray, t: float) -> Memory:
        """At every sensor sample (f_N: the tared wrench [f; tau], or its 3 forces): a collision
        while aligning or inserting → SAFE (lift). A collision is a reading more than the
        threshold away from the zero: the first reading after the last tare (the sensor's
        start-up tare, and SIA's before each insertion, both at rest in free air). What an
        imperfect tare or a drifted sensor leaves would otherwise shift the threshold by as
        much. Before the first zero the reading itself is checked. A non-finite reading (a
        broken cable, a sensor fault) compares false with any threshold: it is a fault that
        ends the episode, lifting first if the arm was heading into the board. After an
        alarm the wrench is averaged until the lift unloads the contact (_average_wrench)."""
        if memory.mode in (Mode.DONE, Mode.FAILED):
            return memory
        if not np.all(np.isfinite(f_N[:3])):
            retreat: tuple[np.ndarray, Phase] | None = None
            if memory.mode == Mode.INSERT:
                retreat = (self.alignment_pose(memory.xy_m) + np.array([0.0, 0.0, self.config.lift_height_m]), Phase.LIFT)
            m = _copy(memory)
            m.stats.outcome, m.stats.reason = Outcome.FAILED, NONFINITE_FT_REASON
            return self._enter(m, Mode.FAILED, t, goal=retreat)
        w = np.zeros(6)
        w[: min(6, len(f_N))] = np.asarray(f_N, float)[:6]
        if t >= memory.force_zero_due_s - 1e-9:
            memory = _copy(memory)
            memory.force_zero_N, memory.force_zero_due_s = w[:3].copy(), math.inf
            memory.wrench_zero = w.copy()
            residual_N = float(np.linalg.norm(memory.force_zero_N))
            memory.stats.max_tare_residual_N = max(memory.stats.max_tare_residual_N, residual_N)
        force_N = float(np.linalg.norm(np.subtract(w[:3], memory.force_zero_N)))
        if not memory.failed.complete:
            return self._average_wrench(memory, w, force_N, t)
        if memory.mode not in (Mode.ALIGN, Mode.INSERT) or not force_N > self.config.collision_threshold_N:
            return memory
        m = _copy(memory)
        # Reported at once (SIA counts it), completed with the averaged wrench later.
        m.failed = FailedAttempt(
            memory.failed.failures + 1,
            np.array(memory.xy_m, float),
            w - memory.wrench_zero,
            1,
            complete=False,
            yaw_rad=memory.yaw_rad,
        )
        m.wrench_sum, m.wrench_until_s = w - memory.wrench_zero, t + self.config.wrench_window_s
        m.stats.collisions += 1
        m.stats.collision_times_s.append(t)
        lift = self.alignment_pose(memory.xy_m) + np.array([0.0, 0.0, self.config.lift_height_m])
        return self._enter(m, Mode.SAFE, t, goal=(lift, Phase.LIFT))

    def _average_wrench(self, memory: Memory, w: np.ndarray, force_N: float, t: float) -> Memory:
        """While a failure's wrench is being averaged: add this reading, or close the window
        (the contact unloaded, or the window's time is up) and complete the report."""
        m = dataclasses.replace(memory)
        in_contact = force_N > self.config.wrench_end_fraction * self.config.collision_threshold_N
        if in_contact and t < memory.wrench_until_s - 1e-9:
            m.wrench_sum = memory.wrench_sum + (w - memory.wrench_zero)
            m.failed = dataclasses.replace(memory.failed, wrench_samples=memory.failed.wrench_samples + 1)
            return m
        n = max(1, memory.failed.wrench_samples)
        m.failed = dataclasses.replace(
            memory.failed, wrench_G=memory.wrench_sum / n, wrench_duration_s=n * self.force_period_s, complete=True
        )
        m.wrench_until_s = math.inf
        return m

    def decide(self, memory: Memory, obs: Observation, t: float) -> Memory:
        """Every decision period: follow the goals, end the episode."""
        mode = memory.mode
        if mode in (Mode.DONE, Mode.FAILED):
            return memory
        if obs.proposal.fault:
            return self._fail(memory, t, f"fault: {obs.proposal.fault}")
        occt_current = memory.goal is not None and obs.occt.goal_id == memory.goal.goal_id
        if occt_current and obs.occt.state == TrackingState.INFEASIBLE and mode in (Mode.ALIGN, Mode.INSERT, Mode.SAFE):
            return self._fail(memory, t, f"infeasible: {obs.occt.reason}")
        reached = occt_current and obs.occt.state == TrackingState.REACHED

        if mode == Mode.INIT:
            return self._start_attempt(memory, obs.proposal, t) if obs.proposal.proposal_id >= 0 else memory
        if mode == Mode.ALIGN and reached:
            m = _copy(memory)
            m.tare_requests += 1  # zero the F/T sensor before each insertion, at rest above the board
            m.force_zero_due_s = t + self.zero_delay_s
            m.stats.attempts += 1
            return self._enter(m, Mode.INSERT, t, goal=(self.approach_pose(memory.xy_m), Phase.INSERT))
        if mode == Mode.INSERT and reached and memory.goal is not None and memory.goal.phase == Phase.INSERT:
            m = _copy(memory)
            m.goal = CartesianGoal(self.cell.insertion_pose(memory.xy_m), Phase.CONTACT, memory.goal.goal_id + 1, memory.yaw_rad)
            return m
        if mode == Mode.INSERT and reached:
            assert memory.goal is not None  # reached: OCCT reports this goal's id
            goal = memory.goal.p_WS_m
            xy_error = np.linalg.norm(obs.p_WS_m[:2] - goal[:2])
            if abs(obs.p_WS_m[2] - goal[2]) <= self.config.depth_tolerance_m and xy_error <= self.cell.xy_tolerance_m:
                m = _copy(memory)
                m.stats.t_insert_s = t - memory.mode_entered_s
                return self._enter(m, Mode.RELEASE, t)
            return memory
        if mode == Mode.SAFE and reached:
            if memory.failed.failures >= self.config.max_failures:
                return self._fail(memory, t, "max_failures")
            proposal = obs.proposal
            if proposal.failures_seen >= memory.failed.failures and proposal.proposal_id > memory.proposal_used:
                return self._start_attempt(memory, proposal, t)
            return memory
        if mode == Mode.RELEASE and t - memory.mode_entered_s >= self.config.release_time_s - 1e-9:
            m = _copy(memory)
            m.stats.outcome = Outcome.SUCCESS
            return self._enter(m, Mode.DONE, t)
        return memory

    def _start_attempt(self, memory: Memory, proposal: ProposalMessage, t: float) -> Memory:
        if proposal.uninsertable:
            return self._fail(memory, t, "uninsertable")
        m = _copy(memory)
        m.xy_m = np.asarray(proposal.xy_m, float).copy()
        m.yaw_rad = float(proposal.yaw_rad)
        m.proposal_used = proposal.proposal_id
        m.stats.attempted_xy_m.append(m.xy_m.tolist())
        m.stats.attempted_yaw_rad.append(m.yaw_rad)
        m.stats.success_probabilities.append(float(proposal.success_probability))
        return self._enter(m, Mode.ALIGN, t, goal=(self.alignment_pose(m.xy_m), Phase.ALIGN))

    def _fail(self, memory: Memory, t: float, reason: str) -> Memory:
        m = _copy(memory)
        m.stats.outcome, m.stats.reason = Outcome.FAILED, reason
        return self._enter(m, Mode.FAILED, t)

    @staticmethod
    def _enter(m: Memory, mode: Mode, t: float, goal: tuple[np.ndarray, Phase] | None = None) -> Memory:
        if goal is not None:
            p, phase = goal
            next_id = 1 if m.goal is None else m.goal.goal_id + 1
            m.goal = CartesianGoal(p_WS_m=np.asarray(p, float), phase=phase, goal_id=next_id, yaw_rad=m.yaw_rad)
        m.mode = mode
        m.mode_entered_s = t
        m.stats.timeline.append((t, mode))
        return m


def _Inserted(memory: Memory) -> InsertedAttempt:
    """The `inserted` message: the attempted offset once SIA has ended the episode with success."""
    if memory.stats.outcome != Outcome.SUCCESS:
        return InsertedAttempt()
    return InsertedAttempt(True, np.asarray(memory.xy_m, float).copy())


def _copy(memory: Memory) -> Memory:
    """A new Memory whose lists can be appended to without touching the old one."""
    stats = dataclasses.replace(
        memory.stats,
        timeline=list(memory.stats.timeline),
        attempted_xy_m=list(memory.stats.attempted_xy_m),
        attempted_yaw_rad=list(memory.stats.attempted_yaw_rad),
        collision_times_s=list(memory.stats.collision_times_s),
        success_probabilities=list(memory.stats.success_probabilities),
    )
    return dataclasses.replace(memory, stats=stats)


def TimelineViolations(timeline: Iterable[tuple[float, int]]) -> list[tuple[str, str]]:
    """Transitions in a timeline that Fig. 3 does not allow."""
    modes = [Mode(m) for _, m in timeline]
    return [(a.name, b.name) for a, b in zip(modes[:-1], modes[1:]) if (a, b) not in ALLOWED_TRANSITIONS]


class SafeInsertionAgent(LeafSystem):
    """SIA as a LeafSystem.

    Inputs:  tared_wrench (6: [f; τ]), tool_pose (RigidTransform X_WS), occt_status
             (OcctStatus), proposal (ProposalMessage), fault (optional str: a station
             fault, non-empty → FAILED "fault: <text>").
    Outputs: goal (CartesianGoal, for OCCT), failed_attempt (FailedAttempt, for the policy),
             inserted (InsertedAttempt: the offset that went in, once the episode succeeded),
             tare_request (1-vector counter, for the F/T sensor), mode (1-vector, Mode),
             episode (EpisodeStats)."""

    def __init__(self, config: SiaConfig, cell: CellFrame, p_WS_start_m: np.ndarray, force_period_s: float):
        super().__init__()
        self._logic = SiaLogic(config, cell, force_period_s)
        self._decision_period_s = config.decision_period_s
        start_goal = CartesianGoal(p_WS_m=np.asarray(p_WS_start_m, float), phase=Phase.ALIGN, goal_id=0)
        initial = Memory(
            goal=start_goal,
            force_zero_due_s=self._logic.zero_delay_s,  # after the sensor's start-up tare
            stats=EpisodeStats(timeline=[(0.0, Mode.INIT)]),
        )
        self._memory = self.DeclareAbstractState(AbstractValue.Make(initial))
        self._wrench = self.DeclareVectorInputPort("tared_wrench", 6)
        self._pose = self.DeclareAbstractInputPort("tool_pose", AbstractValue.Make(RigidTransform()))
        self._occt = self.DeclareAbstractInputPort(
            "occt_status", AbstractValue.Make(OcctStatus(TrackingState.IDLE, "", -1, 0, 0.0))
        )
        self._proposal = self.DeclareAbstractInputPort("proposal", AbstractValue.Make(ProposalMessage()))
        # Optional: the hardware station's fault ("" while healthy); unconnected means healthy.
        self._fault = self.DeclareAbstractInputPort("fault", AbstractValue.Make(""))
        ticket = {self.abstract_state_ticket(self._memory)}

        def memory(context: Any) -> Memory:
            return cast(Memory, context.get_abstract_state(self._memory).get_value())

        self.DeclareAbstractOutputPort(
            "goal", lambda: AbstractValue.Make(start_goal), lambda c, o: o.set_value(memory(c).goal), prerequisites_of_calc=ticket
        )
        self.DeclareAbstractOutputPort(
            "failed_attempt",
            lambda: AbstractValue.Make(FailedAttempt()),
            lambda c, o: o.set_value(memory(c).failed),
            prerequisites_of_calc=ticket,
        )
        self.DeclareAbstractOutputPort(
            "inserted",
            lambda: AbstractValue.Make(InsertedAttempt()),
            lambda c, o: o.set_value(_Inserted(memory(c))),
            prerequisites_of_calc=ticket,
        )
        self.DeclareVectorOutputPort(
            "tare_request", 1, lambda c, o: o.SetFromVector([memory(c).tare_requests]), prerequisites_of_calc=ticket
        )
        self.DeclareVectorOutputPort("mode", 1, lambda c, o: o.SetFromVector([int(memory(c).mode)]), prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort(
            "episode",
            lambda: AbstractValue.Make(EpisodeStats()),
            lambda c, o: o.set_value(memory(c).stats),
            prerequisites_of_calc=ticket,
        )
        # One event at the sensor rate checks the force; every decision period it also decides.
        self.DeclarePeriodicUnrestrictedUpdateEvent(force_period_s, 0.0, self._update)

    @property
    def logic(self) -> SiaLogic:
        return self._logic

    def _update(self, context: Any, state: Any) -> None:
        memory: Memory = context.get_abstract_state(self._memory).get_value()
        if memory.mode in (Mode.DONE, Mode.FAILED):
            return
        t = context.get_time()
        fault = self._fault.Eval(context) if self._fault.HasValue(context) else ""
        if fault:
            state.get_mutable_abstract_state(self._memory).set_value(self._logic.check_fault(memory, fault, t))
            return
        updated = self._logic.check_force(memory, self._wrench.Eval(context), t)
        if t >= memory.next_decision_s - 1e-9:
            observation = Observation(
                p_WS_m=self._pose.Eval(context).translation(),
                occt=self._occt.Eval(context),
                proposal=self._proposal.Eval(context),
            )
            updated = self._logic.decide(updated, observation, t)
            if updated is memory:
                updated = dataclasses.replace(memory)
            updated.next_decision_s = memory.next_decision_s + self._decision_period_s
        if updated is not memory:
            state.get_mutable_abstract_state(self._memory).set_value(updated)
