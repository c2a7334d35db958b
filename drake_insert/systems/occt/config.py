"""OCCT's configuration: the Table I parameters, the phase bounds and the limits."""

import enum
from dataclasses import dataclass, field

from drake_insert.common.validation import Check, CheckFinite


class Phase(enum.StrEnum):
    """OCCT's motion phases; each has its own bounds (a goal names its phase)."""

    ALIGN = "align"
    INSERT = "insert"
    CONTACT = "contact"  # the last millimetres, where the pins meet the board
    LIFT = "lift"


PHASES = tuple(Phase)
LATENCY_MODELS = ("fixed", "measured", "recorded")
IK_METHODS = ("newton", "snopt")


@dataclass
class PhaseBounds:
    """Per-axis bounds of one motion phase: |u| <= b_u, |xdot| <= b_v."""

    max_acceleration_m_s2: float
    max_velocity_m_s: float


@dataclass
class OcctConfig:
    """OCCT parameters. The first four are the learnable ones of Table I (default [range]).

    The phase bounds are chosen so that every Table I parameter set can do the standard
    task (see docs/OCCT.md): a 30 mm move rest to rest in the shortest horizon the ranges
    allow (T = round(0.75 s * 5.99 Hz) = 4 knots = 0.67 s); the insert phase is about the
    slowest that still can, because the pins meet the board during its deceleration.
    """

    v_Q: float = 10.0  # running weight on [x - goal; xdot]  [0, 20]
    v_S: float = 100.0  # terminal weight  [90, 110]; no effect: the plan ends at rest at the goal
    horizon_s: float = 1.0  # T_OCCT  [0.75, 3]
    rate_hz: float = 10.0  # 1/dt  [5, 20];  T = round(horizon_s * rate_hz) knots
    align: PhaseBounds = field(default_factory=lambda: PhaseBounds(0.6, 0.1))
    insert: PhaseBounds = field(default_factory=lambda: PhaseBounds(0.35, 0.07))
    lift: PhaseBounds = field(default_factory=lambda: PhaseBounds(0.6, 0.1))
    # The last millimetres of an insertion, where the pins meet the board: slow, so that the
    # overshoot during the collision reaction stays small (see episode.SafeContactSpeed).
    contact: PhaseBounds = field(default_factory=lambda: PhaseBounds(0.35, 0.01))
    # Largest |dq| of any joint between successive knots (and from the seed to knot 0). A
    # legitimate knot step moves S by at most b_v·dt = 0.1 m/s · 0.2 s = 20 mm, which takes
    # at most ~0.03 rad near the board (0.021 rad measured for 14 mm); leaving the IK branch
    # (an elbow, shoulder or wrist flip) moves some joint by ~1 rad or more.
    max_joint_step_rad: float = 0.2
    # Replan when the measured p_WS is farther than this from the plan, checked every
    # refresh_period_s (the paper's 10 Hz refresh).
    replan_tracking_error_m: float = 0.001
    refresh_period_s: float = 0.1
    # How often a new goal is picked up. SIA lifts on a collision by sending a new goal, and
    # the lift must start within ~10 ms of the 2 N alarm: the commanded insert still moves
    # into the board, so the pin force keeps rising until the lift trajectory is released.
    # Polling at 10 Hz would add up to 100 ms; 2 ms polling + ~3 ms planning stays within
    # 10 ms. The 10 Hz refresh_period_s is only for the tracking-error check.
    goal_poll_period_s: float = 0.002
    # "reached": the released trajectory has ended and the measured S is within
    # reached_tolerance_m of the goal (half the 0.2 mm insertion tolerance) and slower
    # than reached_speed_m_s.
    reached_tolerance_m: float = 1e-4
    reached_speed_m_s: float = 0.002
    # ... and its yaw within this of the goal's: 0.5 mrad turns a pin 25 mm from S's axis
    # (a DIP-40's end pins) by 12.5 um, a fourteenth of its 0.17 mm tolerance.
    reached_yaw_tolerance_rad: float = 0.0005
    # A lift (SIA's SAFE retreat) is planned without the measured velocity components that
    # point away from its goal: it must not carry on into the board. From the measured
    # 16 mm/s approach the LQR decelerates at only ~0.27 m/s², pressing 0.5 mm further and
    # holding the pins above 5 N for 90 ms (closed-loop episode); from rest the peak was 4.6 N.
    lift_from_rest: bool = True
    # A plan computed at time t is released at t + latency: `fixed_latency_s`, for
    # "measured" the planner's wall-clock compute time, for "recorded" a planning time drawn
    # (deterministically per seed and plan) from OCCT's recorded ones
    # (`recorded_planning_times_file`, "" = the committed systems/occt/recorded_planning_times.json)
    # plus the command latency to the robot (the episode passes the driver's).
    latency_model: str = "fixed"
    fixed_latency_s: float = 0.0
    recorded_planning_times_file: str = ""
    # Knot IK: "newton" (Newton from the previous knot, SNOPT if it fails) or "snopt" (SNOPT
    # for every knot, for comparison); both end with a Newton polish and a pose-error check.
    ik_method: str = "newton"

    @property
    def num_knots(self) -> int:
        """T, the number of QP steps: round(horizon_s * rate_hz)."""
        return int(round(self.horizon_s * self.rate_hz))

    @property
    def time_step_s(self) -> float:
        return 1.0 / self.rate_hz

    def bounds(self, phase: str) -> PhaseBounds:
        return {Phase.ALIGN: self.align, Phase.INSERT: self.insert, Phase.CONTACT: self.contact, Phase.LIFT: self.lift}[
            Phase(phase)
        ]

    def Validate(self, path: str = "occt") -> None:
        CheckFinite(self, path)
        Check(self.v_Q >= 0, f"{path}.v_Q", self.v_Q, ">= 0")
        Check(self.v_S >= 0, f"{path}.v_S", self.v_S, ">= 0")
        Check(0 < self.horizon_s <= 10, f"{path}.horizon_s", self.horizon_s, "in (0, 10] s")
        Check(0 < self.rate_hz <= 100, f"{path}.rate_hz", self.rate_hz, "in (0, 100] Hz")
        Check(
            1 <= self.num_knots <= 200,
            f"{path}.horizon_s",
            self.horizon_s,
            f"a horizon of 1 to 200 knots at rate_hz = {self.rate_hz:g} (round(horizon_s * rate_hz) = {self.num_knots})",
        )
        for phase in PHASES:
            b = self.bounds(phase)
            Check(b.max_acceleration_m_s2 > 0, f"{path}.{phase}.max_acceleration_m_s2", b.max_acceleration_m_s2, "> 0")
            Check(b.max_velocity_m_s > 0, f"{path}.{phase}.max_velocity_m_s", b.max_velocity_m_s, "> 0")
        Check(self.max_joint_step_rad > 0, f"{path}.max_joint_step_rad", self.max_joint_step_rad, "> 0")
        Check(self.replan_tracking_error_m > 0, f"{path}.replan_tracking_error_m", self.replan_tracking_error_m, "> 0")
        Check(1e-3 <= self.refresh_period_s <= 1, f"{path}.refresh_period_s", self.refresh_period_s, "in [0.001, 1] s")
        Check(1e-3 <= self.goal_poll_period_s <= 0.1, f"{path}.goal_poll_period_s", self.goal_poll_period_s, "in [0.001, 0.1] s")
        Check(self.reached_tolerance_m > 0, f"{path}.reached_tolerance_m", self.reached_tolerance_m, "> 0")
        Check(self.reached_speed_m_s > 0, f"{path}.reached_speed_m_s", self.reached_speed_m_s, "> 0")
        Check(
            0 < self.reached_yaw_tolerance_rad <= 0.1,
            f"{path}.reached_yaw_tolerance_rad",
            self.reached_yaw_tolerance_rad,
            "in (0, 0.1] rad",
        )
        Check(self.latency_model in LATENCY_MODELS, f"{path}.latency_model", self.latency_model, f"one of {LATENCY_MODELS}")
        Check(0 <= self.fixed_latency_s <= 1, f"{path}.fixed_latency_s", self.fixed_latency_s, "in [0, 1] s")
        if self.latency_model == "recorded":
            from drake_insert.systems.occt.latency import RecordedPlanningTimes

            RecordedPlanningTimes.Load(self.recorded_planning_times_file, f"{path}.recorded_planning_times_file")
        Check(self.ik_method in IK_METHODS, f"{path}.ik_method", self.ik_method, f"one of {IK_METHODS}")
