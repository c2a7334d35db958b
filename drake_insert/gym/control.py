"""`drake_insert/InsertControl-v0`: a control-rate insertion environment on
`pydrake.gym.DrakeGymEnv`: the agent moves the socket's Cartesian goal at 10 Hz, OCCT
tracks it on the same simulated station as `simulate` (no SIA, no PIM).

Each step (0.1 s of diagram time) the action a in [-1, 1]^3 moves the goal by
step_m * a (default 1 mm per step, 10 mm/s), clipped to a box about the nominal insertion
pose x̂* at the perceived board (±3 mm in x and y; from 0.5 mm below x̂* to the start
height); OCCT plans a motion to each new goal, in its slow contact phase within
`sia.approach_clearance_m` of x̂*'s height and in its insert phase above. The observation
(12,) is the socket position p_WS - x̂*, the goal - x̂* (m) and the tared F/T wrench
[f; tau] (sensor frame, N and N·m), as the station's ports give them at the step's end.

The episode ends (terminated) when the socket reaches the insertion depth (its z within
`sia.depth_tolerance_m` of x̂*'s: the pins are in their holes, or they could not be that
low) or when the tared force exceeds max_force_N (the 5 N high-force level: an unsafe
press, a failure); the registration truncates it after 200 steps (20 s). Reward per step,
eq. (5)'s terms at this rate: -the step's duration (summing to the insertion time, not
squared; the last step ends at the termination), -0.1 x the
rise of the peak F/T force during the step (so they sum to -0.1 F_peak), and -100 on a
failure; collisions are not counted (there is no SIA to detect them).

With a board yaw error in the scenario (perception.sigma_yaw_rad = sigma_theta > 0) the
action is a in [-1, 1]^4: a[3] turns the goal's yaw about z_S by step_yaw_rad * a[3]
(default sigma_theta per step), clipped to ±spaces.YAW_BOUND_SIGMAS sigma_theta from the
perceived orientation; OCCT turns the socket to it. The observation (14,) adds the
socket's measured yaw and the goal's (rad) after the 12 above. Without one the spaces are
the (3,) and (12,) above.

reset(seed=...) seeds DrakeGymEnv's RandomGenerator, from which a new diagram is built:
the episode seed (component instance, sensor noise) is its first draw, so a seed gives
the same episode. DrakeGymEnv's reset takes no options. A bad action (NaN, outside
[-1, 1], a wrong shape) is a ValueError before it reaches the diagram; DrakeGymEnv turns
a simulator error inside a step into `truncated` with a warning.
"""

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pydrake.common import RandomGenerator
from pydrake.common.value import AbstractValue
from pydrake.gym import DrakeGymEnv
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_insert.common.validation import Check
from drake_insert.episode.run import MakeOcct
from drake_insert.gym.attempt import _LoadScenario, _YawBound
from drake_insert.gym.spaces import MAX_FORCE_N, MAX_TORQUE_NM
from drake_insert.scenario import FAST_SCENARIO, SampleComponentInstance, Scenario
from drake_insert.stations.sim import MakeStation
from drake_insert.systems.occt.config import Phase
from drake_insert.systems.occt.messages import CartesianGoal
from drake_insert.systems.sia import MAX_COLLISION_THRESHOLD_N

TIME_STEP_S = 0.1  # 10 Hz
MAX_EPISODE_STEPS = 200
DEFAULT_STEP_M = 0.001
WORKSPACE_XY_M = 0.003
BELOW_INSERTION_M = 0.0005
OBSERVATION_BOUND_M = 0.1
FAILURE_PENALTY = 100.0
FORCE_WEIGHT = 0.1
YAW_STEPS_PER_BOUND = 10  # the default yaw step when no sigma_theta is given: the bound / 10


@dataclass
class GoalBox:
    """Where the goal may go: x̂* (3,) and the box about it (m), and with the yaw action
    (max_yaw_rad > 0) the goal's yaw within ±max_yaw_rad."""

    p_WS_insert_m: np.ndarray
    p_WS_start_m: np.ndarray
    step_m: float = DEFAULT_STEP_M
    max_yaw_rad: float = 0.0
    step_yaw_rad: float = 0.0

    @property
    def yaw(self) -> bool:
        return self.max_yaw_rad > 0

    @property
    def low(self) -> np.ndarray:
        return self.p_WS_insert_m - np.array([WORKSPACE_XY_M, WORKSPACE_XY_M, BELOW_INSERTION_M])

    @property
    def high(self) -> np.ndarray:
        return np.array([*(self.p_WS_insert_m[:2] + WORKSPACE_XY_M), max(self.p_WS_start_m[2], self.p_WS_insert_m[2])])

    def next_goal(self, goal_m: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The goal after an action (a checked action in [-1, 1]^3)."""
        moved: np.ndarray = np.clip(goal_m + self.step_m * np.asarray(action, float)[:3], self.low, self.high)
        return moved

    def next_yaw(self, yaw_rad: float, action: np.ndarray) -> float:
        """The goal's yaw after an action (a checked action in [-1, 1]^4)."""
        return float(np.clip(yaw_rad + self.step_yaw_rad * float(action[3]), -self.max_yaw_rad, self.max_yaw_rad))


def CheckControlAction(action: Any, yaw: bool = False) -> np.ndarray:
    """The action as (3,) floats, or (4,) with the yaw step, or a ValueError naming it: a
    NaN or out-of-range goal step must not reach the simulator."""
    a = np.asarray(action, dtype=np.float64) if isinstance(action, (list, tuple, np.ndarray)) else None
    n, names = (4, "(dx, dy, dz, dyaw)") if yaw else (3, "(dx, dy, dz)")
    Check(a is not None and a.shape == (n,), "action", action, f"expected {n} numbers {names} in [-1, 1]")
    assert a is not None
    Check(bool(np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)), "action", a.tolist(), "expected finite numbers in [-1, 1]")
    return a


class GoalStepper(LeafSystem):
    """The agent's action into the diagram: every time_step the goal moves by the action
    (GoalBox.next_goal, and next_yaw with the yaw action) and gets a new id, OCCT's `goal`
    input; `observation` is [p_WS - x̂*, goal - x̂*, tared wrench] (12,), then with the yaw
    action the socket's measured yaw from R_WS and the goal's (14,). R_WS: the perceived
    insertion orientation (the yaw's reference)."""

    def __init__(
        self,
        box: GoalBox,
        approach_clearance_m: float,
        time_step_s: float = TIME_STEP_S,
        R_WS: RotationMatrix | None = None,
    ):
        super().__init__()
        self._box = box
        self._R_SW = (R_WS if R_WS is not None else RotationMatrix()).inverse().matrix()
        self._contact_below_z_m = box.p_WS_insert_m[2] + approach_clearance_m
        n = 4 if box.yaw else 3
        self._action = self.DeclareVectorInputPort("action", n)
        self._tool_pose = self.DeclareAbstractInputPort("tool_pose", AbstractValue.Make(RigidTransform()))
        self._wrench = self.DeclareVectorInputPort("tared_wrench", 6)
        # goal (3), goal id, and the goal's yaw with the yaw action
        self._state = self.DeclareDiscreteState(np.array([*box.p_WS_start_m, 0.0] + ([0.0] if box.yaw else [])))
        self.DeclarePeriodicDiscreteUpdateEvent(time_step_s, 0.0, self._step)
        self.DeclareAbstractOutputPort(
            "goal", lambda: AbstractValue.Make(CartesianGoal(box.p_WS_start_m, Phase.INSERT, 0)), self._goal
        )
        self.DeclareVectorOutputPort("observation", 14 if box.yaw else 12, self._observation)

    def _step(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).get_value()
        n = 4 if self._box.yaw else 3
        action = self._action.Eval(context) if self._action.HasValue(context) else np.zeros(n)
        goal = self._box.next_goal(x[:3], action)
        changed = not np.array_equal(goal, x[:3])
        yaw = []
        if self._box.yaw:
            yaw = [self._box.next_yaw(float(x[4]), action)]
            changed = changed or yaw[0] != x[4]
        discrete_state.get_mutable_vector(self._state).set_value(np.array([*goal, x[3] + (1.0 if changed else 0.0), *yaw]))

    def _goal(self, context, output) -> None:
        x = context.get_discrete_state(self._state).get_value()
        phase = Phase.CONTACT if x[2] < self._contact_below_z_m else Phase.INSERT
        output.set_value(CartesianGoal(x[:3].copy(), phase, int(x[3]), float(x[4]) if self._box.yaw else 0.0))

    def _observation(self, context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).get_value()
        X_WS = self._tool_pose.Eval(context)
        ref = self._box.p_WS_insert_m
        parts = [X_WS.translation() - ref, x[:3] - ref, self._wrench.Eval(context)]
        if self._box.yaw:  # the measured yaw about z_S from R_WS (as OCCT's planner measures it)
            R = self._R_SW @ X_WS.rotation().matrix()
            parts.append(np.array([math.atan2(R[1, 0], R[0, 0]), x[4]]))
        output.SetFromVector(np.concatenate(parts))


def ObservationBounds(max_yaw_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The observation's bounds; with the yaw action the two yaws' (the measured one may
    overshoot the goal's bound: ±pi)."""
    high = np.concatenate([np.full(6, OBSERVATION_BOUND_M), np.repeat([MAX_FORCE_N, MAX_TORQUE_NM], 3)])
    if max_yaw_rad > 0:
        high = np.concatenate([high, [math.pi, max_yaw_rad]])
    return -high, high


class InsertControlEnv(DrakeGymEnv):
    """See the module. scenario: a scenario file or Scenario (default: the fast cell),
    overrides: `field=value` strings as in `--set`."""

    def __init__(
        self,
        scenario: str | Path | Scenario = FAST_SCENARIO,
        overrides=(),
        step_m: float = DEFAULT_STEP_M,
        max_force_N: float = MAX_COLLISION_THRESHOLD_N,
        max_yaw_rad: float | None = None,
        step_yaw_rad: float | None = None,
    ):
        Check(0 < step_m <= 0.01, "step_m", step_m, "in (0, 0.01] m per step")
        Check(0 < max_force_N <= MAX_FORCE_N, "max_force_N", max_force_N, f"in (0, {MAX_FORCE_N:g}] N")
        self._scenario = _LoadScenario(scenario, tuple(overrides))
        self.step_m, self.max_force_N = step_m, max_force_N
        self.max_yaw_rad = _YawBound(self._scenario, max_yaw_rad)
        if step_yaw_rad is None:
            step_yaw_rad = self._scenario.perception.sigma_yaw_rad or self.max_yaw_rad / YAW_STEPS_PER_BOUND
        Check(
            self.max_yaw_rad == 0 or 0 < step_yaw_rad <= self.max_yaw_rad,
            "step_yaw_rad",
            step_yaw_rad,
            f"in (0, {self.max_yaw_rad:g}] rad per step",
        )
        self.step_yaw_rad = float(step_yaw_rad) if self.max_yaw_rad > 0 else 0.0
        n = 4 if self.max_yaw_rad > 0 else 3
        self._outcome = ""
        self._peak_N = 0.0
        self._reported_peak_N = 0.0
        self._rewarded_s = 0.0
        low, high = ObservationBounds(self.max_yaw_rad)
        super().__init__(
            simulator=self._make_simulator,
            time_step=TIME_STEP_S,
            action_space=spaces.Box(-1.0, 1.0, (n,), np.float64),
            observation_space=spaces.Box(low, high, low.shape, np.float64),
            reward=self._reward,
            action_port_id="action",
            observation_port_id="observation",
            reset_handler=self._reset_handler,
        )
        self.metadata: dict[str, Any] = {"render_modes": []}

    @property
    def outcome(self) -> str:
        """ "success", "failure: ..." once the episode has ended, else ""."""
        return self._outcome

    def _make_simulator(self, generator: RandomGenerator) -> Simulator:
        scenario = self._scenario
        self.episode_seed = int(generator())
        instance = SampleComponentInstance(scenario, self.episode_seed)
        builder = DiagramBuilder()
        station, poses = MakeStation(scenario, instance=instance)
        builder.AddNamedSystem("station", station)
        _, occt = MakeOcct(scenario, poses, self.episode_seed)
        builder.AddNamedSystem("occt", occt)
        box = GoalBox(
            np.asarray(poses.p_WS_insert_m, float),
            np.asarray(poses.p_WS_start_m, float),
            self.step_m,
            self.max_yaw_rad,
            self.step_yaw_rad,
        )
        stepper = builder.AddNamedSystem("goal_stepper", GoalStepper(box, scenario.sia.approach_clearance_m, R_WS=poses.R_WS))
        tare = builder.AddNamedSystem("tare_request", ConstantVectorSource(np.zeros(1)))
        builder.Connect(station.GetOutputPort("measured_joint_state"), occt.GetInputPort("measured_joint_state"))
        builder.Connect(occt.GetOutputPort("joint_trajectory"), station.GetInputPort("joint_trajectory"))
        builder.Connect(stepper.GetOutputPort("goal"), occt.GetInputPort("goal"))
        builder.Connect(station.GetOutputPort("tool_pose"), stepper.GetInputPort("tool_pose"))
        builder.Connect(station.GetOutputPort("tared_wrench"), stepper.GetInputPort("tared_wrench"))
        builder.Connect(tare.get_output_port(), station.GetInputPort("tare_request"))
        builder.ExportInput(stepper.GetInputPort("action"), "action")
        builder.ExportOutput(stepper.GetOutputPort("observation"), "observation")
        diagram = builder.Build()
        diagram.set_name("insert_control")
        simulator = Simulator(diagram)
        self._box = box
        self._depth_tolerance_m = scenario.sia.depth_tolerance_m
        wrench_port, pose_port = station.GetOutputPort("tared_wrench"), station.GetOutputPort("tool_pose")
        # The socket height is checked every 10 ms (its forward kinematics is a Python call),
        # the force at every step.
        check = {"next_s": 0.0}

        def monitor(root_context) -> EventStatus:
            station_context = station.GetMyContextFromRoot(root_context)
            force_N = float(np.linalg.norm(wrench_port.Eval(station_context)[:3]))
            self._peak_N = max(self._peak_N, force_N) if math.isfinite(force_N) else math.inf
            if not force_N <= self.max_force_N:
                self._outcome = f"failure: force {force_N:.3g} N above {self.max_force_N:g} N"
                return EventStatus.ReachedTermination(diagram, self._outcome)
            t = root_context.get_time()
            if t >= check["next_s"]:
                check["next_s"] = t + 0.01
                z = pose_port.Eval(station_context).translation()[2]
                if z <= box.p_WS_insert_m[2] + self._depth_tolerance_m:
                    self._outcome = "success"
                    return EventStatus.ReachedTermination(diagram, self._outcome)
            return EventStatus.Succeeded()

        simulator.set_monitor(monitor)
        return simulator

    def _reset_handler(self, simulator: Simulator, context, seed) -> None:
        # DrakeGymEnv set the default context after Initialize: initialize it again.
        self._outcome, self._peak_N, self._reported_peak_N, self._rewarded_s = "", 0.0, 0.0, 0.0
        simulator.Initialize()

    def _reward(self, system, context) -> float:
        t = context.get_time()
        elapsed_s, self._rewarded_s = t - self._rewarded_s, t  # the last step may end early
        rise = min(self._peak_N, MAX_FORCE_N) - self._reported_peak_N
        self._reported_peak_N += rise
        penalty = FAILURE_PENALTY if self._outcome.startswith("failure") else 0.0
        return -elapsed_s - FORCE_WEIGHT * rise - penalty

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        observation, info = super().reset(seed=seed, options=options)
        return observation, {**info, "episode_seed": self.episode_seed}

    def step(self, action):
        if self.simulator is None:
            raise RuntimeError("step: call reset() first")
        if self._outcome:
            raise RuntimeError(f"step: the episode has ended ({self._outcome}); call reset() first")
        observation, reward, terminated, truncated, info = super().step(CheckControlAction(action, self.max_yaw_rad > 0))
        info = {
            **info,
            "outcome": self._outcome,
            "sim_time_s": self.simulator.get_context().get_time(),
            "peak_force_N": self._peak_N,
        }
        return observation, reward, terminated, truncated, info
