"""The spaces the drake_insert environments share, and the check of an action against them.

Action: the next insertion offset from the perceived nominal pose, and a give-up flag
  {"offset_m": Box(-L, L, (2,)), "give_up": Discrete(2)}   (give_up = 1: "no pose will fit")
and, in an environment made for a scenario with a board yaw error (max_yaw_rad > 0), the
socket's turn about its z axis from the perceived nominal orientation
  "yaw_rad": Box(-Y, Y, (1,))                                (Y = YAW_BOUND_SIGMAS sigma_theta)
Observation: the failed attempts so far, padded to max_attempts, their contact
observations, and the part's tolerance. Row k of every failed_* / contact_* array is the
k-th failure when failed_mask[k] = 1, zeros after; its contact rows are real when also
contact_mask[k] = 1 (a wrench was measured; Attempt-v0 always has one, Insert-v0 when SIA
averaged F/T readings before the lift):
  failed_offsets_m (K, 2)       the failed offset, m
  failed_mask (K,)              MultiBinary
  failed_yaw_rad (K,)           the failed yaw, rad (only with the yaw action)
  contact_mask (K,)             MultiBinary
  contact_wrench_G (K, 6)       the averaged tared wrench [f; tau] in the sensor frame G, N and N·m
  contact_readings (K,)         how many sensor readings were averaged (sets the noise)
  contact_cop_m (K, 2)          its centre of pressure in the socket frame S, m
  contact_normal_force_N (K,)   and the normal force it was read at, N
  tolerance_m (1,)              the part's radial tolerance
The CoP and normal force are the wrench's (cell.contact_observation.CentreOfPressure, with
the part's lever arm), given for agents that learn; PIM conditions on the wrench itself.
The bounds are finite (a learner normalizes by them): the wrench is clipped to
±MAX_FORCE_N and ±MAX_TORQUE_NM (beyond a wrist sensor's range; SIA stops far below) and
the CoP to ±MAX_COP_M (a CoP that far out, from a near-zero normal force, says nothing).
"""

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from drake_insert.cell.contact_observation import AveragedWrench, CentreOfPressure
from drake_insert.common.validation import Check

MAX_TOLERANCE_M = 0.01  # observation bound of the radial tolerance (the paper part: 0.2 mm)
MAX_READINGS = 2**31 - 1
MAX_FORCE_N = 1000.0
MAX_TORQUE_NM = 100.0
MAX_COP_M = 0.1
_WRENCH_BOUND = np.repeat([MAX_FORCE_N, MAX_TORQUE_NM], 3)
# The yaw action's bound in board yaw sigmas: a perception yaw error beyond 10 sigma_theta
# has probability ~1e-23, so no insertable task needs a wider turn.
YAW_BOUND_SIGMAS = 10.0


def ScenarioYawBound_rad(perception_sigma_yaw_rad: float, instance_yaw_rad: list[float], max_yaw_rad: float | None) -> float:
    """The yaw action's bound Y (0: no yaw action) of an environment for a scenario:
    max_yaw_rad if given, else YAW_BOUND_SIGMAS sigma_theta; a scenario with a board yaw
    error (sigma_theta > 0 or a given one) needs Y > 0 and beyond that error."""
    if max_yaw_rad is None:
        max_yaw_rad = YAW_BOUND_SIGMAS * perception_sigma_yaw_rad
    Check(
        math.isfinite(max_yaw_rad) and 0 <= max_yaw_rad <= math.pi, "max_yaw_rad", max_yaw_rad, "expected a number in [0, pi] rad"
    )
    if instance_yaw_rad:
        Check(
            abs(instance_yaw_rad[0]) < max_yaw_rad,
            "max_yaw_rad",
            max_yaw_rad,
            f"expected above the scenario's board yaw error |instance.perception_yaw_error_rad|"
            f" = {abs(instance_yaw_rad[0]):g} rad",
        )
    return float(max_yaw_rad)


def ActionSpace(max_offset_m: float, max_yaw_rad: float = 0.0) -> spaces.Dict:
    """The action space; with max_yaw_rad > 0 it has the yaw too."""
    fields: dict[str, spaces.Space] = {
        "offset_m": spaces.Box(-max_offset_m, max_offset_m, (2,), np.float64),
        "give_up": spaces.Discrete(2),
    }
    if max_yaw_rad > 0:
        fields["yaw_rad"] = spaces.Box(-max_yaw_rad, max_yaw_rad, (1,), np.float64)
    return spaces.Dict(fields)


def ObservationSpace(max_attempts: int, max_offset_m: float, max_yaw_rad: float = 0.0) -> spaces.Dict:
    """The observation space; with max_yaw_rad > 0 it has the failed yaws too."""
    k = max_attempts
    yaw: dict[str, spaces.Space] = {}
    if max_yaw_rad > 0:
        yaw["failed_yaw_rad"] = spaces.Box(-max_yaw_rad, max_yaw_rad, (k,), np.float64)
    return spaces.Dict(
        {
            "failed_offsets_m": spaces.Box(-max_offset_m, max_offset_m, (k, 2), np.float64),
            **yaw,
            "failed_mask": spaces.MultiBinary(k),
            "contact_mask": spaces.MultiBinary(k),
            "contact_wrench_G": spaces.Box(np.tile(-_WRENCH_BOUND, (k, 1)), np.tile(_WRENCH_BOUND, (k, 1)), (k, 6), np.float64),
            "contact_readings": spaces.Box(0, MAX_READINGS, (k,), np.int64),
            "contact_cop_m": spaces.Box(-MAX_COP_M, MAX_COP_M, (k, 2), np.float64),
            "contact_normal_force_N": spaces.Box(-MAX_FORCE_N, MAX_FORCE_N, (k,), np.float64),
            "tolerance_m": spaces.Box(0.0, MAX_TOLERANCE_M, (1,), np.float64),
        }
    )


def ClipWrench(wrench_G: np.ndarray) -> np.ndarray:
    """A wrench (..., 6) inside the observation's bounds."""
    clipped: np.ndarray = np.clip(wrench_G, -_WRENCH_BOUND, _WRENCH_BOUND)
    return clipped


def ClipCop(cop_m: np.ndarray) -> np.ndarray:
    """A CoP (..., 2) inside the observation's bounds (nan, from a zero normal force: 0)."""
    clipped: np.ndarray = np.clip(np.nan_to_num(cop_m, nan=0.0), -MAX_COP_M, MAX_COP_M)
    return clipped


class FailureHistory:
    """The padded failure history of one episode, the observation's failed_* and contact_*
    rows (see the module). lever_arm_m: the part's sensor-to-tip lever arm (for the CoP);
    yaw: the observation has the failed yaws (an environment with the yaw action)."""

    def __init__(self, max_attempts: int, tolerance_m: float, lever_arm_m: float, yaw: bool = False):
        self.tolerance_m, self.lever_arm_m, self.yaw = tolerance_m, lever_arm_m, yaw
        k = max_attempts
        self.offsets_m = np.zeros((k, 2))
        self.yaw_rad = np.zeros(k)
        self.mask = np.zeros(k, dtype=np.int8)
        self.contact_mask = np.zeros(k, dtype=np.int8)
        self.wrench_G = np.zeros((k, 6))
        self.readings = np.zeros(k, dtype=np.int64)
        self.cop_m = np.zeros((k, 2))
        self.normal_force_N = np.zeros(k)
        self.count = 0

    def add(self, offset_m: np.ndarray, wrench_G: np.ndarray | None = None, readings: int = 0, yaw_rad: float = 0.0) -> None:
        """Appends a failure at offset_m (and yaw_rad), with its averaged wrench and
        readings if one was measured."""
        k = self.count
        self.offsets_m[k], self.mask[k], self.yaw_rad[k] = offset_m, 1, yaw_rad
        if wrench_G is not None and readings > 0:
            wrench_G = ClipWrench(np.asarray(wrench_G, float))
            cop, fz = CentreOfPressure(wrench_G, self.lever_arm_m)
            self.cop_m[k], self.normal_force_N[k] = ClipCop(cop), fz
            self.contact_mask[k], self.wrench_G[k], self.readings[k] = 1, wrench_G, min(int(readings), MAX_READINGS)
        self.count += 1

    def observation(self) -> dict[str, np.ndarray]:
        """An observation of ObservationSpace (copies)."""
        yaw = {"failed_yaw_rad": self.yaw_rad.copy()} if self.yaw else {}
        return {
            "failed_offsets_m": self.offsets_m.copy(),
            **yaw,
            "failed_mask": self.mask.copy(),
            "contact_mask": self.contact_mask.copy(),
            "contact_wrench_G": self.wrench_G.copy(),
            "contact_readings": self.readings.copy(),
            "contact_cop_m": self.cop_m.copy(),
            "contact_normal_force_N": self.normal_force_N.copy(),
            "tolerance_m": np.array([self.tolerance_m]),
        }


def ObservedWrench(observation: dict[str, np.ndarray], k: int) -> AveragedWrench | None:
    """The k-th failure's contact observation as PIM takes it (None: pass/fail only)."""
    if not observation["contact_mask"][k]:
        return None
    return AveragedWrench(np.array(observation["contact_wrench_G"][k], float), int(observation["contact_readings"][k]))


def ObservedPose(observation: dict[str, np.ndarray], k: int) -> np.ndarray:
    """The k-th failed pose as a policy is told it (api.AttemptedPose): the offset (x, y),
    or (x, y, theta) when that attempt was turned."""
    xy = np.array(observation["failed_offsets_m"][k], float)
    yaw = float(observation["failed_yaw_rad"][k]) if "failed_yaw_rad" in observation else 0.0
    return xy if yaw == 0.0 else np.append(xy, yaw)


def CheckAction(action: Any, max_offset_m: float, max_yaw_rad: float = 0.0) -> tuple[np.ndarray, bool]:
    """(pose, give_up) of an action, the pose the offset (2,), or (x, y, theta) with the
    yaw action (max_yaw_rad > 0); or a ScenarioError (a ValueError) naming the field: an
    agent's NaN or out-of-range pose must not reach the simulator."""
    keys = ("offset_m", "give_up", "yaw_rad") if max_yaw_rad > 0 else ("offset_m", "give_up")
    Check(
        isinstance(action, dict) and all(key in action for key in keys),
        "action",
        action,
        "expected a dict with keys offset_m (2 numbers, m)"
        + (", yaw_rad (1 number, rad)" if max_yaw_rad > 0 else "")
        + " and give_up (0 or 1)",
    )
    offset = np.asarray(action["offset_m"], dtype=np.float64)
    Check(offset.shape == (2,), "action.offset_m", action["offset_m"], "expected 2 numbers (x, y) in m")
    x, y = float(offset[0]), float(offset[1])
    Check(
        math.isfinite(x) and math.isfinite(y) and abs(x) <= max_offset_m and abs(y) <= max_offset_m,
        "action.offset_m",
        [x, y],
        f"expected finite numbers in [-{max_offset_m:g}, {max_offset_m:g}] m",
    )
    give_up = action["give_up"]
    Check(np.ndim(give_up) == 0 and give_up in (0, 1), "action.give_up", give_up, "expected 0 or 1")
    if max_yaw_rad > 0:
        yaw = np.asarray(action["yaw_rad"], dtype=np.float64).reshape(-1)
        Check(yaw.shape == (1,), "action.yaw_rad", action["yaw_rad"], "expected 1 number (theta) in rad")
        theta = float(yaw[0])
        Check(
            math.isfinite(theta) and abs(theta) <= max_yaw_rad,
            "action.yaw_rad",
            theta,
            f"expected a finite number in [-{max_yaw_rad:g}, {max_yaw_rad:g}] rad",
        )
        return np.array([x, y, theta]), bool(give_up)
    return offset, bool(give_up)
