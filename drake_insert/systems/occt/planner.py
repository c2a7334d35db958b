"""OCCT — the Optimal Configurable Cartesian Tracker (paper Sec. IV-B, eq. (2)).

`CartesianPlanner` is the pure core: a constrained finite-horizon LQR on the translation of
the tool frame S (a double integrator per axis, solved as one QP with OSQP), then inverse
kinematics of every knot at the fixed orientation R_WS, then a cubic-Hermite joint
trajectory. The QP and IK programs are built once and updated in place at every replan.

`Occt` is the thin LeafSystem around it: it polls the goal, plans in events, releases each
plan after the configured latency and outputs the released trajectories from its state.

Frames: W world, S the socket frame (pin-tip centre, z up along the pins). p_WS is the
position of S in W; the orientation is R_WS (aligned with the perceived board) turned by the
goal's yaw about z_S. A move from one yaw to another turns S along a quintic smoothstep
over the plan's horizon (rest to rest in the angle, like the translation), at every knot.
"""

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.solvers import MathematicalProgram
from pydrake.trajectories import PiecewisePolynomial

from drake_insert.cell.arm import SOCKET_FRAME
from drake_insert.cell.kinematics import SocketIk
from drake_insert.systems.occt.config import PHASES, OcctConfig, Phase
from drake_insert.systems.occt.qp import RestToRestReach_m, TranslationQp


@dataclass
class Plan:
    """One planned move: T+1 knots from t0, the QP solution and its joint trajectory.

    An infeasible plan has feasible=False, a reason, no trajectories, and the knots that
    were computed before the failure (empty arrays when the QP failed)."""

    feasible: bool
    reason: str
    times_s: np.ndarray  # (T+1,)
    p_WS_m: np.ndarray  # (T+1, 3)
    v_WS_m_s: np.ndarray  # (T+1, 3)
    u_m_s2: np.ndarray  # (T, 3)
    q: np.ndarray  # (T+1, nq)
    joint_trajectory: PiecewisePolynomial | None
    cartesian_trajectory: PiecewisePolynomial | None
    compute_s: float


def InfeasiblePlan(
    reason: str,
    nq: int,
    times_s: np.ndarray | None = None,
    p: np.ndarray | None = None,
    v: np.ndarray | None = None,
    u: np.ndarray | None = None,
) -> Plan:
    def arr(x: np.ndarray | None, cols: int) -> np.ndarray:
        return np.zeros((0, cols)) if x is None else x

    return Plan(
        feasible=False,
        reason=reason,
        times_s=np.zeros(0) if times_s is None else times_s,
        p_WS_m=arr(p, 3),
        v_WS_m_s=arr(v, 3),
        u_m_s2=arr(u, 3),
        q=np.zeros((0, nq)),
        joint_trajectory=None,
        cartesian_trajectory=None,
        compute_s=0.0,
    )


def JointVelocity(J: np.ndarray, v_WS: np.ndarray, w_WS: np.ndarray | None = None) -> np.ndarray:
    """q̇ = J^+ [w_WS; v_WS]: S translating at v_WS and turning at w_WS (default: not turning)."""
    V_WS = np.zeros(6)
    V_WS[3:] = v_WS
    if w_WS is not None:
        V_WS[:3] = w_WS
    try:
        return cast(np.ndarray, np.linalg.solve(J, V_WS))  # J is square and regular where Newton converged
    except np.linalg.LinAlgError:
        return cast(np.ndarray, np.linalg.lstsq(J, V_WS, rcond=None)[0])


def YawProfile(yaw0_rad: float, yaw_goal_rad: float, T: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(T+1,) yaw and yaw rate at the knots: a quintic smoothstep from yaw0 to the goal over
    T steps (zero rate and acceleration at both ends); all zeros without a turn."""
    if yaw0_rad == yaw_goal_rad:
        return np.full(T + 1, float(yaw_goal_rad)), np.zeros(T + 1)
    u = np.arange(T + 1) / T
    s = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    ds = 30.0 * u * u * (1.0 - u) ** 2 / (T * dt)
    delta = yaw_goal_rad - yaw0_rad
    return yaw0_rad + delta * s, delta * ds


class CartesianPlanner:
    """Plans a rest-to-rest move of S to a goal: eq. (2) QP, then IK of every knot.

    The QP program is built once per horizon length T and cached; the IK program once.
    Every replan updates them in place (initial state, goal, bounds, weights, dt)."""

    def __init__(self, plant: MultibodyPlant, config: OcctConfig, R_WS: RotationMatrix, frame_name: str = SOCKET_FRAME):
        self._plant = plant
        self._frame_S = plant.GetFrameByName(frame_name)
        self._R_WS = RotationMatrix(R_WS)
        self._qps: dict[int, TranslationQp] = {}
        self._ik = SocketIk(plant, self._R_WS, config.ik_method)
        self._velocity_limits = plant.GetVelocityUpperLimits()
        self.set_config(config)

    @property
    def config(self) -> OcctConfig:
        return self._config

    @property
    def R_WS(self) -> RotationMatrix:
        return self._R_WS

    def set_config(self, config: OcctConfig) -> None:
        """New parameters (e.g. from the learner); the programs are kept and updated."""
        config.Validate()
        self._config = dataclasses.replace(config)
        self._ik.method = config.ik_method

    def inverse_kinematics(self, p_WS_m: npt.ArrayLike, q_seed: npt.ArrayLike) -> tuple[np.ndarray | None, str]:
        """q with S at p_WS_m and R_WS, near q_seed (no step cap): e.g. a start configuration
        from scenario.task.seed_joint_positions_rad. Returns (q, "") or (None, why)."""
        q, _, why = self._ik.solve(np.asarray(p_WS_m, float).reshape(3), np.asarray(q_seed, float).reshape(-1))
        return q, why

    def yaw_rad(self, R_WS_measured: RotationMatrix) -> float:
        """The yaw of a measured socket orientation about z_S from R_WS (atan2 of the
        relative rotation's x axis; a pure turn about z_S for the orientations OCCT
        commands)."""
        R = self._R_WS.matrix().T @ R_WS_measured.matrix()
        return float(math.atan2(R[1, 0], R[0, 0]))

    def qp_program(self, T: int) -> MathematicalProgram:
        """The cached QP program for T steps (built on first use)."""
        return self._qp(T).prog

    @property
    def ik_program(self) -> MathematicalProgram:
        return self._ik.prog

    def _qp(self, T: int) -> TranslationQp:
        if T not in self._qps:
            self._qps[T] = TranslationQp(T, self._config.time_step_s)
        return self._qps[T]

    def plan(
        self,
        p0_m: npt.ArrayLike,
        v0_m_s: npt.ArrayLike,
        goal_m: npt.ArrayLike,
        phase: str,
        q_seed: npt.ArrayLike,
        t0_s: float = 0.0,
        yaw0_rad: float = 0.0,
        yaw_goal_rad: float = 0.0,
    ) -> Plan:
        """Plans from p_WS = p0_m moving at v0_m_s to rest at goal_m, with the bounds of
        `phase`, IK seeded from q_seed; times are absolute, starting at t0_s. The yaw of S
        about its z axis from R_WS goes from yaw0_rad to yaw_goal_rad. Never raises: any
        failure is a Plan with feasible=False and the reason."""
        start = time.perf_counter()
        try:
            plan = self._plan(p0_m, v0_m_s, goal_m, phase, q_seed, t0_s, yaw0_rad, yaw_goal_rad)
        except Exception as e:  # Drake or solver errors become an infeasible plan, never an exception.
            plan = InfeasiblePlan(f"planner error: {type(e).__name__}: {e}", self._plant.num_positions())
        plan.compute_s = time.perf_counter() - start
        return plan

    def _plan(
        self,
        p0_m: npt.ArrayLike,
        v0_m_s: npt.ArrayLike,
        goal_m: npt.ArrayLike,
        phase: str,
        q_seed: npt.ArrayLike,
        t0_s: float,
        yaw0_rad: float = 0.0,
        yaw_goal_rad: float = 0.0,
    ) -> Plan:
        config, nq = self._config, self._plant.num_positions()
        p0, v0, goal = (np.asarray(x, float).reshape(-1) for x in (p0_m, v0_m_s, goal_m))
        q_seed = np.asarray(q_seed, float).reshape(-1)
        if phase not in PHASES:
            return InfeasiblePlan(f"unknown phase {phase!r} (expected one of {PHASES})", nq)
        if p0.size != 3 or v0.size != 3 or goal.size != 3 or q_seed.size != nq:
            return InfeasiblePlan("p0, v0, goal need 3 values and q_seed one per joint", nq)
        if not all(np.all(np.isfinite(x)) for x in (p0, v0, goal, q_seed)) or not math.isfinite(t0_s):
            return InfeasiblePlan("non-finite start state, goal or seed", nq)
        if not (math.isfinite(yaw0_rad) and math.isfinite(yaw_goal_rad)) or abs(yaw_goal_rad) > math.pi:
            return InfeasiblePlan(f"yaw goal {yaw_goal_rad} rad: expected a finite angle in [-pi, pi]", nq)
        T, dt = config.num_knots, config.time_step_s
        bounds = config.bounds(phase)
        if phase == Phase.CONTACT:  # the slow contact move takes as long as its speed bound needs
            needed_s = (
                1.2
                * (
                    float(np.max(np.abs(goal - p0))) / bounds.max_velocity_m_s
                    + bounds.max_velocity_m_s / bounds.max_acceleration_m_s2
                )
                + 2.0 * dt
            )
            T = max(T, int(math.ceil(needed_s / dt)))
        if T < 1:
            return InfeasiblePlan(f"horizon {config.horizon_s} s is shorter than one step of {dt} s", nq)
        qp = self._qp(T)
        qp.update(p0 - goal, v0, dt, bounds, config.v_Q, config.v_S)
        result, e, v, u = qp.solve()
        if not result.is_success():
            d = float(np.max(np.abs(goal - p0)))
            return InfeasiblePlan(
                f"QP {result.get_solution_result().name}: a {d * 1e3:.1f} mm move (largest axis) from "
                f"|v0| = {np.max(np.abs(v0)):.3f} m/s in {T * dt:.2f} s with {phase} bounds "
                f"b_u = {bounds.max_acceleration_m_s2} m/s², b_v = {bounds.max_velocity_m_s} m/s "
                f"(rest-to-rest reach ≈ {RestToRestReach_m(bounds, T * dt) * 1e3:.1f} mm)",
                nq,
            )
        times = t0_s + dt * np.arange(T + 1)
        p = goal + e
        yaw, yaw_rate = YawProfile(yaw0_rad, yaw_goal_rad, T, dt)
        z_S = self._R_WS.matrix()[:, 2]
        q_knots = np.zeros((T + 1, nq))
        qdot_knots = np.zeros((T + 1, nq))
        q_prev, qdot_prev = q_seed, np.zeros(nq)
        for k in range(T + 1):
            # Seed: the previous knot moved on by its velocity (first-order prediction).
            q, J, why = self._ik.solve(p[k], q_prev + (dt * qdot_prev if k > 0 else 0.0), float(yaw[k]))
            if q is None:
                where = f"knot {k}/{T}, p_WS = {np.round(p[k], 4).tolist()} m"
                return InfeasiblePlan(f"IK failed at {where}: {why}", nq, times, p, v, u)
            assert J is not None  # solve returns J with every q
            step = np.abs(q - q_prev)
            if np.max(step) > config.max_joint_step_rad:
                j = int(np.argmax(step))
                return InfeasiblePlan(
                    f"IK jump at knot {k}/{T}: joint {j} moves {step[j]:.3f} rad > max_joint_step_rad "
                    f"{config.max_joint_step_rad} rad (left the IK branch)",
                    nq,
                    times,
                    p,
                    v,
                    u,
                )
            qdot_knots[k] = qdot_prev = JointVelocity(J, v[k], None if yaw_rate[k] == 0.0 else yaw_rate[k] * z_S)
            q_knots[k] = q_prev = q
        why = self._check_joint_speed(times, q_knots, qdot_knots)
        if why:
            return InfeasiblePlan(why, nq, times, p, v, u)
        return Plan(
            feasible=True,
            reason="",
            times_s=times,
            p_WS_m=p,
            v_WS_m_s=v,
            u_m_s2=u,
            q=q_knots,
            joint_trajectory=PiecewisePolynomial.CubicHermite(times, q_knots.T, qdot_knots.T),
            cartesian_trajectory=PiecewisePolynomial.CubicHermite(times, p.T, v.T),
            compute_s=0.0,
        )

    def _check_joint_speed(self, times: np.ndarray, q: np.ndarray, qdot: np.ndarray) -> str:
        """Joint speeds at the knots and at the middle of every cubic segment within limits."""
        h = np.diff(times)[:, None]
        qdot_mid = 1.5 * (q[1:] - q[:-1]) / h - 0.25 * (qdot[:-1] + qdot[1:])
        for speeds, where in ((qdot, times), (qdot_mid, times[:-1] + 0.5 * h[:, 0])):
            ratio = np.abs(speeds) / self._velocity_limits
            if np.max(ratio) > 1.0:
                k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
                return (
                    f"joint {j} speed {abs(speeds[k, j]):.2f} rad/s at t = {where[k]:.3f} s exceeds its "
                    f"limit {self._velocity_limits[j]:.3f} rad/s"
                )
        return ""
