"""`Occt`, the LeafSystem around the planner: it polls SIA's goal, plans in events, releases
each plan after the configured latency and outputs the released trajectories from its state."""

import copy
import dataclasses
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import numpy.typing as npt
from pydrake.common.value import AbstractValue
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from drake_insert.cell.arm import SOCKET_FRAME
from drake_insert.systems.occt.config import OcctConfig, Phase
from drake_insert.systems.occt.latency import RecordedPlanningTimes
from drake_insert.systems.occt.messages import CartesianGoal, OcctStatus, TrackingState
from drake_insert.systems.occt.planner import CartesianPlanner


@dataclass(frozen=True)
class _Pending:
    """A computed plan waiting for its release (its trajectories start at planned_t0_s)."""

    release_time_s: float
    planned_t0_s: float
    joint_trajectory: PiecewisePolynomial
    cartesian_trajectory: PiecewisePolynomial
    state: TrackingState  # TRACKING or INFEASIBLE
    reason: str
    goal_id: int
    compute_s: float


@dataclass(frozen=True)
class _OcctState:
    """Everything Occt remembers: the released trajectories and status (the outputs), the
    current goal, the pending plan and the next tracking check.

    Immutable and shared when the Simulator copies the state (it does so at every
    unrestricted update, i.e. every poll; deep-copying the trajectories would cost
    0.1-0.4 ms each time). Updates replace the whole object."""

    joint_trajectory: PiecewisePolynomial
    cartesian_trajectory: PiecewisePolynomial
    status: OcctStatus
    goal: CartesianGoal | None
    pending: _Pending | None
    next_refresh_s: float

    def __deepcopy__(self, memo: dict[int, Any]) -> "_OcctState":
        return self


class Occt(LeafSystem):
    """OCCT as a LeafSystem.

    Input ports:  goal (CartesianGoal), measured_joint_state (q then v, 2·nq).
    Output ports: joint_trajectory (PiecewisePolynomial q(t), absolute time),
                  cartesian_trajectory (PiecewisePolynomial p_WS(t)), status (OcctStatus).
    Before the first goal the trajectories hold q_initial. The outputs are the state's
    objects (treat them as read-only) and do not depend on the inputs directly.

    One periodic unrestricted update every goal_poll_period_s: plans on a new goal_id,
    releases a plan once its latency has passed (the trajectory then starts at the release
    time), marks "reached", and every refresh_period_s replans on a tracking error above
    replan_tracking_error_m. An infeasible plan releases a hold at the measured q.
    The status turns to "tracking" with the new goal_id as soon as a plan is computed and
    to "infeasible" (with the reason) when an infeasible plan is released.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        config: OcctConfig,
        R_WS: RotationMatrix,
        q_initial: npt.ArrayLike,
        infeasible_goal_id: int = -1,
        seed: int = 0,
        command_latency_s: float = 0.0,
    ):
        """infeasible_goal_id: fault injection — the plan for that goal id fails (as a QP or
        IK without solution would); -1 for none. seed and command_latency_s are for
        latency_model "recorded": the draws of the planning times, and the delay to the robot
        added to each."""
        super().__init__()
        self._infeasible_goal_id = infeasible_goal_id
        self._seed, self._command_latency_s = int(seed), float(command_latency_s)
        self._recorded: RecordedPlanningTimes | None = None
        if config.latency_model == "recorded":
            self._recorded = RecordedPlanningTimes.Load(config.recorded_planning_times_file)
        self._planner = CartesianPlanner(plant, config, R_WS)
        self._config = self._planner.config
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._frame_S = plant.GetFrameByName(SOCKET_FRAME)
        nq = plant.num_positions()
        q_initial = np.asarray(q_initial, float).reshape(nq)
        p_initial = self._p_WS(q_initial)
        initial = _OcctState(
            joint_trajectory=_hold(q_initial),
            cartesian_trajectory=_hold(p_initial),
            status=OcctStatus(TrackingState.IDLE, "no goal received", -1, 0, 0.0),
            goal=None,
            pending=None,
            next_refresh_s=0.0,
        )
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        self._goal_port = self.DeclareAbstractInputPort("goal", AbstractValue.Make(CartesianGoal(p_initial, Phase.ALIGN, -1)))
        self._measured_port = self.DeclareVectorInputPort("measured_joint_state", 2 * nq)
        for name in ("joint_trajectory", "cartesian_trajectory", "status"):
            model = getattr(initial, name)
            self.DeclareAbstractOutputPort(
                name,
                lambda model=model: AbstractValue.Make(model),
                lambda context, output, name=name: output.set_value(getattr(self._state(context), name)),
                prerequisites_of_calc={self.abstract_state_ticket(self._state_index)},
            )
        self.DeclarePeriodicUnrestrictedUpdateEvent(config.goal_poll_period_s, 0.0, self._update)

    @property
    def planner(self) -> CartesianPlanner:
        return self._planner

    def _state(self, context: Any) -> _OcctState:
        return cast(_OcctState, context.get_abstract_state(self._state_index).get_value())

    def _p_WS(self, q: np.ndarray) -> np.ndarray:
        self._plant.SetPositions(self._plant_context, q)
        X_WS = self._plant.CalcRelativeTransform(self._plant_context, self._plant.world_frame(), self._frame_S)
        return cast(np.ndarray, X_WS.translation())

    def measured_yaw_rad(self, q: np.ndarray) -> float:
        """The yaw of S at q about z_S from the task's R_WS."""
        self._plant.SetPositions(self._plant_context, q)
        X_WS = self._plant.CalcRelativeTransform(self._plant_context, self._plant.world_frame(), self._frame_S)
        return self._planner.yaw_rad(X_WS.rotation())

    def _measured(self, context: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measured (q, p_WS, v_WS = J_v q̇)."""
        x = self._measured_port.Eval(context)
        nq = self._plant.num_positions()
        q, qdot = x[:nq], x[nq:]
        p = self._p_WS(q)
        W = self._plant.world_frame()
        J_v = self._plant.CalcJacobianTranslationalVelocity(
            self._plant_context, JacobianWrtVariable.kV, self._frame_S, np.zeros(3), W, W
        )
        return q, p, J_v @ qdot

    def _make_pending(
        self,
        t: float,
        goal: CartesianGoal,
        q: np.ndarray,
        p: np.ndarray,
        v: np.ndarray,
        plan_index: int,
        yaw0_rad: float = 0.0,
    ) -> _Pending:
        """yaw0_rad: the yaw the last goal commanded; the measured one instead if they differ
        by more than 1 urad (a turn cut short by a new goal)."""
        if goal.phase == Phase.LIFT and self._config.lift_from_rest:
            v = np.where(v * (goal.p_WS_m - p) < 0.0, 0.0, v)
        if goal.yaw_rad != 0.0 or yaw0_rad != 0.0:
            measured = self.measured_yaw_rad(q)
            yaw0_rad = measured if abs(measured - yaw0_rad) > 1e-6 else yaw0_rad
        plan = self._planner.plan(p, v, goal.p_WS_m, goal.phase, q, t0_s=t, yaw0_rad=yaw0_rad, yaw_goal_rad=goal.yaw_rad)
        if goal.goal_id == self._infeasible_goal_id:
            plan = dataclasses.replace(plan, feasible=False, reason="injected fault: planner without solution")
        if self._recorded is not None:
            planning_s = self._recorded.Draw(self._config.num_knots, self._seed, plan_index)
            latency_s = planning_s + self._command_latency_s
        elif self._config.latency_model == "measured":
            latency_s = plan.compute_s
        else:
            latency_s = self._config.fixed_latency_s
        if plan.feasible:
            joint, cartesian, state, reason = plan.joint_trajectory, plan.cartesian_trajectory, TrackingState.TRACKING, ""
        else:  # hold where the arm is
            joint, cartesian, state, reason = _hold(q), _hold(p), TrackingState.INFEASIBLE, plan.reason
        return _Pending(t + latency_s, t, joint, cartesian, state, reason, goal.goal_id, plan.compute_s)

    def _update(self, context: Any, state: Any) -> None:
        """The poll: plan on a new goal id (or, every refresh_period_s, on a tracking error),
        release a plan whose latency has passed, and mark the goal reached."""
        t = context.get_time()
        old = self._state(context)
        joint, cartesian, status = old.joint_trajectory, old.cartesian_trajectory, old.status
        goal, pending, next_refresh_s = old.goal, old.pending, old.next_refresh_s
        measured = None  # (q, p_WS, v_WS), evaluated at most once

        new_goal = self._goal_port.Eval(context) if self._goal_port.HasValue(context) else None
        if new_goal is not None and (goal is None or new_goal.goal_id != goal.goal_id):
            yaw0 = goal.yaw_rad if goal is not None else 0.0
            goal = dataclasses.replace(new_goal, p_WS_m=np.array(new_goal.p_WS_m, float).reshape(3))
            measured = self._measured(context)
            pending = self._make_pending(t, goal, *measured, old.status.plans, yaw0)
        elif t >= next_refresh_s - 1e-9:
            next_refresh_s += self._config.refresh_period_s
            if pending is None and status.state in (TrackingState.TRACKING, TrackingState.REACHED):
                measured = self._measured(context)
                error_m = np.linalg.norm(measured[1] - cartesian.value(t).reshape(3))
                if error_m > self._config.replan_tracking_error_m:
                    assert goal is not None  # tracking or reached only after a goal
                    pending = self._make_pending(t, goal, *measured, old.status.plans, goal.yaw_rad)
        if pending is not None and pending is not old.pending:  # a new plan was computed
            # "tracking" the new goal at once, so that a stale "reached" is never reported.
            status = OcctStatus(TrackingState.TRACKING, "", pending.goal_id, status.plans + 1, pending.compute_s)

        if pending is not None and t >= pending.release_time_s - 1e-9:
            joint = _shifted(pending.joint_trajectory, t - pending.planned_t0_s)
            cartesian = _shifted(pending.cartesian_trajectory, t - pending.planned_t0_s)
            status = OcctStatus(pending.state, pending.reason, pending.goal_id, status.plans, pending.compute_s)
            pending = None

        if status.state == TrackingState.TRACKING and pending is None and t >= cartesian.end_time():
            q, p, v = measured if measured is not None else self._measured(context)
            assert goal is not None  # tracking only after a goal
            yaw_ok = abs(self.measured_yaw_rad(q) - goal.yaw_rad) <= self._config.reached_yaw_tolerance_rad
            if (
                np.linalg.norm(p - goal.p_WS_m) <= self._config.reached_tolerance_m
                and np.linalg.norm(v) <= self._config.reached_speed_m_s
                and yaw_ok
            ):
                status = dataclasses.replace(status, state=TrackingState.REACHED)

        new = (joint, cartesian, status, goal, pending, next_refresh_s)
        previous = (old.joint_trajectory, old.cartesian_trajectory, old.status, old.goal, old.pending, old.next_refresh_s)
        if any(a is not b for a, b in zip(new, previous)):
            state.get_mutable_abstract_state(self._state_index).set_value(_OcctState(*new))


def _hold(value: np.ndarray) -> PiecewisePolynomial:
    """A constant trajectory (defined for all time)."""
    return PiecewisePolynomial(np.asarray(value, float).reshape(-1, 1))


def _shifted(trajectory: PiecewisePolynomial, shift_s: float) -> PiecewisePolynomial:
    """The trajectory delayed by shift_s (a copy; the same object when shift_s is 0)."""
    if shift_s == 0.0:
        return trajectory
    shifted = copy.copy(trajectory)
    shifted.shiftRight(shift_s)
    return shifted
