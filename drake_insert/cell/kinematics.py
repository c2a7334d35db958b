"""The cell's kinematics, in one place: where the task puts the socket (TaskConfig,
CellPoses), forward kinematics of the socket frame S, the one IK for a socket pose, and the
scripted straight-line moves used to exercise the station without SIA and OCCT."""

import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import SnoptSolver
from pydrake.trajectories import PiecewisePolynomial

from drake_insert.cell.arm import FT_SENSOR_WELD, SOCKET_FRAME, MakeArmPlant
from drake_insert.cell.components import BoardSpec, ComponentInstance, ComponentSpec
from drake_insert.common.validation import Check, CheckFinite, ScenarioError


@dataclass
class TaskConfig:
    """Where the insertion goes: depth of the pin tips below the board's top surface, and
    where the arm starts, above the perceived alignment pose."""

    insertion_depth_m: float = 0.0025
    start_height_above_board_m: float = 0.025
    # Initial guess for the start configuration's IK (picks the elbow-up, wrist-down branch).
    seed_joint_positions_rad: list[float] = field(default_factory=lambda: [math.pi, -1.45, 2.05, -2.17, -math.pi / 2, 0.0])

    def Validate(self, pin_length_m: float, path: str = "task") -> None:
        CheckFinite(self, path)
        Check(
            0 < self.insertion_depth_m < pin_length_m,
            f"{path}.insertion_depth_m",
            self.insertion_depth_m,
            f"in (0, component.pin_length_m = {pin_length_m})",
        )
        Check(
            0 < self.start_height_above_board_m <= 0.5,
            f"{path}.start_height_above_board_m",
            self.start_height_above_board_m,
            "in (0, 0.5] m",
        )
        Check(
            len(self.seed_joint_positions_rad) == 6,
            f"{path}.seed_joint_positions_rad",
            self.seed_joint_positions_rad,
            "6 joint angles",
        )
        Check(
            all(abs(q) <= 2 * math.pi for q in self.seed_joint_positions_rad),
            f"{path}.seed_joint_positions_rad",
            self.seed_joint_positions_rad,
            "angles within the UR10's +-2 pi joint limits",
        )


@dataclass
class CellPoses:
    """The poses that a controller knows (perceived) and the ones the simulator uses (true)."""

    X_WB_true: RigidTransform
    X_WB_perceived: RigidTransform
    R_WS: RotationMatrix  # socket orientation for insertion: aligned with the perceived board
    p_WS_insert_m: np.ndarray  # nominal insertion pose x* at the perceived board
    p_WS_start_m: np.ndarray  # where the arm starts, above the perceived board
    q_start: np.ndarray


def ComputeCellPoses(
    component: ComponentSpec,
    board: BoardSpec,
    task: TaskConfig,
    instance: ComponentInstance,
    arm_plant: MultibodyPlant | None = None,
) -> CellPoses:
    """True and perceived board poses, the nominal insertion pose and the start configuration
    (IK above the perceived board). Raises ScenarioError if the arm cannot reach it.

    The perceived board frame is the true one moved by the perception error (in B) and
    turned by its yaw error about z_B; the socket is aligned with the perceived board
    (R_WS), so a yaw error turns the true holes against the pins."""
    X_WB_true = board.X_WB()
    R_WB = X_WB_true.rotation()
    e_W = R_WB.multiply(np.array([*instance.perception_error_m, 0.0]))
    yaw = float(instance.perception_yaw_error_rad)
    R_WB_perceived = R_WB if yaw == 0.0 else R_WB.multiply(RotationMatrix.MakeZRotation(yaw))
    X_WB_perceived = RigidTransform(R_WB_perceived, X_WB_true.translation() + e_W)
    p_insert = X_WB_perceived.multiply(np.array([0.0, 0.0, -task.insertion_depth_m]))
    p_start = X_WB_perceived.multiply(np.array([0.0, 0.0, task.start_height_above_board_m]))
    if arm_plant is None:
        arm_plant, _ = MakeArmPlant(component)
    q_start = SolveToolIk(arm_plant, R_WB_perceived, p_start, np.array(task.seed_joint_positions_rad))
    if q_start is None:
        raise ScenarioError(
            f"board.position_m: {list(board.position_m)} cannot be reached by the UR10 with the socket "
            "pointing down; expected a board within the arm's workspace (about 0.3-1.2 m from the base)"
        )
    return CellPoses(X_WB_true, X_WB_perceived, R_WB_perceived, p_insert, p_start, q_start)


def SolveToolIk(plant: MultibodyPlant, R_WS: RotationMatrix, p_WS: np.ndarray, q_seed: np.ndarray) -> np.ndarray | None:
    """Joint angles that put the socket frame at (R_WS, p_WS), near q_seed; None if none."""
    q, _, _ = SocketIk(plant, R_WS).solve(np.asarray(p_WS, float), np.asarray(q_seed, float))
    return q


class SocketKinematics:
    """Forward kinematics of the socket frame S (and of the F/T sensor's measurement frame F)
    on an arm plant, with one reused context: every module's FK of S is this one."""

    def __init__(self, arm_plant: MultibodyPlant):
        self._plant = arm_plant
        self._context = arm_plant.CreateDefaultContext()
        self._frame = arm_plant.GetFrameByName(SOCKET_FRAME)
        self._frame_F = arm_plant.GetJointByName(FT_SENSOR_WELD).frame_on_child()

    def X_WS(self, q: np.ndarray) -> RigidTransform:
        """The socket pose at joint angles q (6,)."""
        self._plant.SetPositions(self._context, q)
        return self._frame.CalcPoseInWorld(self._context)

    def X_WS_X_WF(self, q: np.ndarray) -> tuple[RigidTransform, RigidTransform]:
        """The socket pose and the sensor frame's pose at q (6,)."""
        self._plant.SetPositions(self._context, q)
        return self._frame.CalcPoseInWorld(self._context), self._frame_F.CalcPoseInWorld(self._context)

    def p_WS_m(self, q_samples: np.ndarray) -> np.ndarray:
        """Socket positions (n, 3) at each row of q_samples (n, 6)."""
        return np.array([self.X_WS(q).translation() for q in q_samples]).reshape(-1, 3)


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
        length = cast(float, np.linalg.norm(end - start))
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
    q: np.ndarray | None
    q_knots, q, ik = [], np.asarray(q_seed, float), SocketIk(arm_plant, R_WS)
    for p in positions:
        q, _, _ = ik.solve(p, q)
        if q is None:
            raise RuntimeError(f"no IK solution for the socket at {p}")
        q_knots.append(q)
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        np.array(times), np.column_stack(q_knots), np.zeros(6), np.zeros(6)
    )


class SocketIk:
    """The one IK of the socket pose: q with S at p_WS and R_WS exactly, near a seed (the
    seed's IK branch).

    Newton's method on the 6-D pose error with the plant's spatial Jacobian, from the seed
    (a prediction from the previous knot, at most a few cm away: 1-2 steps to 1e-10). If it
    does not converge (or with ik_method "snopt"), the reused InverseKinematics program is
    solved with SNOPT from the same seed and its point is polished by Newton. That program
    pins R_WS with position constraints on two more points of S (L = 0.1 m along z_S and
    x_S) rather than an OrientationConstraint, whose trace-based error is quadratic in the
    angle (SNOPT then stops ~6e-4 rad off). Either way the pose error is checked, and a
    solution is returned only within CONVERGED_M."""

    CONVERGED_M = 1e-10  # Newton stop: position error [m] and orientation error [rad]
    NEWTON_ITERATIONS = 10
    POLISH_ITERATIONS = 5
    MAX_NEWTON_STEP_RAD = 0.5  # a larger step means Newton left the seed's basin
    LEVER_M = 0.1

    def __init__(self, plant: MultibodyPlant, R_WS: RotationMatrix, method: str = "newton"):
        frame_S = plant.GetFrameByName(SOCKET_FRAME)
        self._plant, self._frame_S, self._R_WS_matrix = plant, frame_S, R_WS.matrix()
        self._W = plant.world_frame()
        self._context = plant.CreateDefaultContext()
        self.method = method
        self._q_lower, self._q_upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        # Bounds are expressed in frame A: W turned by R_WS, so S's axes are A's axes.
        self._ik = InverseKinematics(plant, with_joint_limits=True)
        X_WA, L, zero = RigidTransform(R_WS), self.LEVER_M, np.zeros(3)
        self._origin = self._ik.AddPositionConstraint(frame_S, zero, self._W, X_WA, zero, zero)
        self._z_point = self._ik.AddPositionConstraint(frame_S, [0.0, 0.0, L], self._W, X_WA, zero, zero)
        self._x_point = self._ik.AddPositionConstraint(frame_S, [L, 0.0, 0.0], self._W, X_WA, zero, zero)
        self.prog = self._ik.prog()
        self._snopt = SnoptSolver()
        self._turned_iks: dict[float, SocketIk] = {}

    def _turned(self, yaw_rad: float) -> "SocketIk":
        """The SNOPT program of S turned by yaw_rad from R_WS, for the fallback (the last
        few kept)."""
        key = float(yaw_rad)
        ik = self._turned_iks.get(key)
        if ik is None:
            R = RotationMatrix(self._R_WS_matrix).multiply(RotationMatrix.MakeZRotation(key))
            ik = SocketIk(self._plant, R, self.method)
            if len(self._turned_iks) >= 8:
                self._turned_iks.pop(next(iter(self._turned_iks)))
            self._turned_iks[key] = ik
        ik.method = self.method
        return ik

    def _set_target(self, p_WS: np.ndarray) -> None:
        """S's origin at p_A; the z point on A's z line through it, above it; the x point in
        A's xz plane through it, on the +x side (the sides exclude the flipped solutions)."""
        p_A, inf, half = self._R_WS_matrix.T @ p_WS, np.inf, 0.5 * self.LEVER_M
        self._origin.evaluator().set_bounds(p_A, p_A)
        self._z_point.evaluator().set_bounds([p_A[0], p_A[1], p_A[2] + half], [p_A[0], p_A[1], inf])
        self._x_point.evaluator().set_bounds([p_A[0] + half, p_A[1], -inf], [inf, p_A[1], inf])

    def _error_and_jacobian(self, p_WS: np.ndarray, q: np.ndarray, R_WS: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pose error [rotation vector of R_WS·R_WS(q)^T; p_WS - p_WS(q)] and the 6×nq spatial
        Jacobian [J_w; J_v] of S's origin (q̇ = v for this arm), all in W."""
        self._plant.SetPositions(self._context, q)
        X = self._plant.CalcRelativeTransform(self._context, self._W, self._frame_S)
        err = np.empty(6)
        err[:3] = RotationVector(R_WS @ X.rotation().matrix().T)
        err[3:] = p_WS - X.translation()
        J = self._plant.CalcJacobianSpatialVelocity(
            self._context, JacobianWrtVariable.kV, self._frame_S, np.zeros(3), self._W, self._W
        )
        return err, J

    def _newton(self, p_WS: np.ndarray, q: np.ndarray, iterations: int, R_WS: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(q, J(q)) with the pose error (to S at p_WS and R_WS) below CONVERGED_M, or None."""
        for i in range(iterations + 1):
            err, J = self._error_and_jacobian(p_WS, q, R_WS)
            if max(abs(err)) <= self.CONVERGED_M:
                return q, J
            if i == iterations:
                return None
            try:
                dq = np.linalg.solve(J, err)
            except np.linalg.LinAlgError:
                return None
            if max(abs(dq)) > self.MAX_NEWTON_STEP_RAD:
                return None
            q = q + dq
        return None

    def solve(
        self, p_WS: np.ndarray, q_seed: np.ndarray, yaw_rad: float = 0.0
    ) -> tuple[np.ndarray | None, np.ndarray | None, str]:
        """Returns (q, J(q), "") or (None, None, why). yaw_rad: S turned by it about its z
        axis from R_WS (a commanded yaw); the SNOPT fallback then uses a program of its own."""
        R = self._R_WS_matrix if yaw_rad == 0.0 else self._R_WS_matrix @ RotationMatrix.MakeZRotation(yaw_rad).matrix()
        found = self._newton(p_WS, q_seed, self.NEWTON_ITERATIONS, R) if self.method == "newton" else None
        if found is None:
            program = self if yaw_rad == 0.0 else self._turned(yaw_rad)
            program._set_target(p_WS)
            result = program._snopt.Solve(program.prog, q_seed, None)
            # SNOPT's own status is not trusted either way: its point is accepted iff Newton
            # polishes it to the exact pose (it sometimes stops 1e-8 m or 1e-6 rad short).
            found = self._newton(p_WS, result.GetSolution(program._ik.q()), self.POLISH_ITERATIONS, R)
            if found is None:
                return None, None, f"no pose solution (SNOPT {result.get_solution_result().name})"
        q, J = found
        if np.any(q < self._q_lower) or np.any(q > self._q_upper):
            return None, None, "joint limits"
        return q, J, ""


def RotationVector(R: np.ndarray) -> np.ndarray:
    """axis·angle of a rotation matrix, accurate for tiny angles (acos of the trace is not:
    it resolves only ~1e-8 rad near identity)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    w = (0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01))  # axis·sin(angle)
    s, c = math.hypot(*w), 0.5 * (r00 + r11 + r22 - 1.0)  # sin and cos of the angle
    if c < 0.0:  # beyond 90°: Drake's AngleAxis is accurate there (and the axis well defined)
        aa = RotationMatrix(R).ToAngleAxis()
        return cast(np.ndarray, aa.axis() * aa.angle())
    scale = math.atan2(s, c) / s if s > 1e-300 else 1.0
    return np.array(w) * scale
