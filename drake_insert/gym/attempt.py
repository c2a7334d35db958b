"""`drake_insert/Attempt-v0`: the geometric task simulator (episode/tasks.py) as a
Gymnasium environment, the adaptation policy's problem without physics.

An episode is one task (a socket with possibly bent pins, a perception error): each step
the agent gives the next insertion offset from the perceived pose, or gives up (spaces.py);
an attempt succeeds iff every pin tip lands within the tolerance of its hole. Reward: the
terms of eq. (6) as they occur, -2 per attempt and -100 on failure (max_attempts failed
attempts) or on a false give-up (the task was insertable); PIM's computation time, the
third term, is the agent's own and not the environment's. The episode ends on success,
give-up or the last failed attempt (terminated: the budget is part of the task).

Each failed attempt comes with its contact observation, the averaged tared wrench the
geometric simulator produces for it (episode/tasks.TaskWrenchModel: the touching pins
share the contact force, plus the F/T sensor's averaged noise), and its centre of
pressure (spaces.py): the observation PIM's contact feedback conditions on.

reset(seed=...) draws the task and the sensor noise from the environment's generator (the
same seed, the same task and wrenches); options={"task": Task} sets the task instead
(pim-bench's tasks) and options={"noise_seed": s} the noise (pim-bench's stream for the
policy seed s, so the wrenches are pim-bench's too), and
options={"overrides": ["defects.p_bend=0.5", ...]} changes the part or the regime for the
episode (any scenario field: component.*, board.*, defects.*, perception.*).

`AttemptVectorEnv` steps many tasks at once in numpy (gymnasium.make_vec's
"vector_entry_point" mode); "sync" and "async" wrap AttemptEnv as usual.

With a board yaw error in the scenario (perception.sigma_yaw_rad > 0, or a given
instance.perception_yaw_error_rad) the action has the yaw too (spaces.py: "yaw_rad", within
max_yaw_rad, default spaces.YAW_BOUND_SIGMAS sigma_theta), an attempt at (x, y, theta)
inserts iff every tip is within its tolerance (Task.feasible with the turned pins and
holes), the observation has each failure's yaw, and a give-up is false when some
(x, y, theta) inserts (as pim-bench counts it). Without one the spaces and arithmetic are
the translation-only ones.
"""

from pathlib import Path

import gymnasium
import numpy as np
import yaml
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from pydrake.common.yaml import yaml_dump_typed

from drake_insert.cell.components import pin_tolerances_m, rotate_xy, sample_instance
from drake_insert.cell.contact_observation import FirstContacts, LoadWeights, TouchingPins, WindowReadings
from drake_insert.episode.rewards import FAILURE_PENALTY, TRIAL_WEIGHT
from drake_insert.episode.tasks import Task, TaskWrenchModel
from drake_insert.gym.spaces import (
    ActionSpace,
    CheckAction,
    ClipCop,
    ClipWrench,
    FailureHistory,
    ObservationSpace,
    ScenarioYawBound_rad,
)
from drake_insert.scenario import DEFAULT_SCENARIO, ApplyOverride, LoadScenario, Scenario, ScenarioFromDict

DEFAULT_MAX_OFFSET_M = 0.002  # action bound: 10 tolerances, 20 sigmas of the camera


def _LoadScenario(scenario: str | Path | Scenario, overrides) -> Scenario:
    if isinstance(scenario, Scenario):
        return _Override(scenario, overrides) if overrides else scenario
    return LoadScenario(scenario, list(overrides))


def HasBoardYaw(scenario: Scenario) -> bool:
    """Whether the scenario's tasks have a board yaw error (sampled or given)."""
    return scenario.perception.sigma_yaw_rad > 0 or bool(scenario.instance.perception_yaw_error_rad)


def _YawBound(scenario: Scenario, max_yaw_rad: float | None) -> float:
    """The yaw action's bound for the scenario (0: no yaw action; see ScenarioYawBound_rad)."""
    if max_yaw_rad is None and not HasBoardYaw(scenario):
        return 0.0
    bound = ScenarioYawBound_rad(scenario.perception.sigma_yaw_rad, scenario.instance.perception_yaw_error_rad, max_yaw_rad)
    if HasBoardYaw(scenario) and bound == 0.0:
        raise ValueError(
            "max_yaw_rad: 0.0: expected > 0 rad: the scenario has a board yaw error (instance.perception_yaw_error_rad)"
        )
    return bound


def _Override(scenario: Scenario, overrides) -> Scenario:
    """A copy of the scenario with `field=value` overrides, checked as LoadScenario checks."""
    data = yaml.safe_load(yaml_dump_typed(scenario))
    for item in overrides:
        ApplyOverride(data, item)
    return ScenarioFromDict(data)


class AttemptEnv(gymnasium.Env):
    """See the module. scenario: a scenario file or Scenario (its component, board, defect
    and perception models), overrides: `field=value` strings as in `--set`."""

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        scenario: str | Path | Scenario = DEFAULT_SCENARIO,
        overrides=(),
        max_attempts: int = 20,
        max_offset_m: float = DEFAULT_MAX_OFFSET_M,
        max_yaw_rad: float | None = None,
    ):
        if max_attempts < 1:
            raise ValueError(f"max_attempts: {max_attempts}: expected an integer >= 1")
        self._source, self._overrides = scenario, tuple(overrides)
        self._base = _LoadScenario(scenario, self._overrides)
        self.max_attempts = max_attempts
        self.max_offset_m = max_offset_m
        self.max_yaw_rad = _YawBound(self._base, max_yaw_rad)
        self.action_space = ActionSpace(max_offset_m, self.max_yaw_rad)
        self.observation_space = ObservationSpace(max_attempts, max_offset_m, self.max_yaw_rad)
        self._scenario = self._base
        self._task: Task | None = None
        self._done = True

    @property
    def scenario(self) -> Scenario:
        """The scenario of the environment (before an episode's overrides)."""
        return self._base

    @property
    def task(self) -> Task | None:
        return self._task

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        overrides = tuple(options.get("overrides", ()))
        self._scenario = _Override(self._base, overrides) if overrides else self._base
        s = self._scenario
        yaw = self.max_yaw_rad > 0
        if not yaw and HasBoardYaw(s):
            # The action is an offset (x, y) and the fast feasibility below is translation-only.
            raise ValueError(
                f"perception.sigma_yaw_rad: {s.perception.sigma_yaw_rad!r}: expected 0 and no "
                "instance.perception_yaw_error_rad: this environment was made without the yaw action "
                "(give the yaw in its scenario or overrides)"
            )
        if "task" in options:
            task = options["task"]
            if not yaw and task.board_yaw_rad != 0.0:
                raise ValueError(
                    f"options.task.board_yaw_rad: {task.board_yaw_rad!r}: expected 0: this environment "
                    "was made without the yaw action"
                )
            if yaw and task.nominal_pin_xy_m is None:  # a turned attempt needs the pin positions
                task = Task(task.pin_offsets_m, task.board_error_m, task.board_yaw_rad, s.component.nominal_pin_xy_m())
            self._task = task
        else:
            instance = sample_instance(s.component, s.defects, s.perception, s.instance, self.np_random)
            self._task = Task.FromInstance(instance, s.component.nominal_pin_xy_m())
        self._delta_m = pin_tolerances_m(s.component, s.board)  # (num_pins,), as pim-bench
        self._wrench_model = TaskWrenchModel.FromComponent(s.pim.contact, s.component, self._delta_m)
        # RunTask's noise stream for a policy seed, or the environment's generator.
        self._noise = np.random.default_rng([int(options["noise_seed"]), 1]) if "noise_seed" in options else self.np_random
        self._tips_m = self._task.pin_offsets_m - self._task.board_error_m  # tip k lands at xy + tips[k]
        self._history = FailureHistory(self.max_attempts, float(np.min(self._delta_m)), self._wrench_model.lever_arm_m, yaw=yaw)
        self._attempts = 0
        self._done = False
        return self._observation(), {"attempts": 0}

    def _observation(self) -> dict:
        return self._history.observation()

    def step(self, action):
        if self._done:
            raise RuntimeError("step: the episode has ended; call reset() first")
        pose, give_up = CheckAction(action, self.max_offset_m, self.max_yaw_rad)
        yaw = len(pose) > 2
        if give_up:
            self._done = True
            false_give_up = self._task.insertable(self._delta_m, turn=yaw)
            info = {"attempts": self._attempts, "success": False, "gave_up": True, "insertable": false_give_up}
            return self._observation(), -FAILURE_PENALTY if false_give_up else 0.0, True, False, info
        self._attempts += 1
        offset = pose[:2]
        if yaw:  # the pose as RunTask gives it (api.AttemptedPose): (x, y) when not turned
            theta = float(pose[2])
            pose = offset if theta == 0.0 else pose
            success = self._task.feasible(pose, self._delta_m)
        else:
            theta = 0.0
            d = offset + self._tips_m
            success = bool(np.all(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] <= self._delta_m * self._delta_m))
        reward = -TRIAL_WEIGHT
        if not success:
            wrench = self._wrench_model.wrench(self._task, pose, self._noise)
            if wrench is None:
                self._history.add(offset, yaw_rad=theta)
            else:
                self._history.add(offset, wrench.wrench_G, wrench.readings(self._wrench_model.config), yaw_rad=theta)
            if self._attempts == self.max_attempts:
                reward -= FAILURE_PENALTY
        self._done = success or self._attempts == self.max_attempts
        info = {"attempts": self._attempts, "success": success, "gave_up": False}
        return self._observation(), reward, self._done, False, info


def CentresOfPressure(wrench_G: np.ndarray, lever_arm: float) -> tuple[np.ndarray, np.ndarray]:
    """contact_observation.CentreOfPressure on (m, 6) wrenches: CoPs (m, 2) in S and normal
    forces f_Sz (m,) (S = G turned by pi about x, at the lever arm along the tool axis)."""
    f, tau = wrench_G[:, :3], wrench_G[:, 3:]
    tau_S_x = tau[:, 0] + lever_arm * f[:, 1]
    tau_S_y = -(tau[:, 1] - lever_arm * f[:, 0])
    fz = -f[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.column_stack([-tau_S_y / fz, tau_S_x / fz])
    return cop, fz


def SimulateWrenches(
    model: TaskWrenchModel, pin_offsets_m: np.ndarray, tips_m: np.ndarray, xy_m: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """contact_observation.SimulateWrench on m failed attempts at once: pin offsets d and tip
    offsets d - e (m, K, 2), offsets xy (m, 2); the averaged wrenches (m, 6) in G (every
    attempt must touch: a failure). The touching tips share the contact force with the
    model's load weights, a force f_k down S's z at (x_k, y_k) is (0, 0, -f_k) in G with the
    moment f_k (y_k, x_k, 0), and the sensor's noise averages over the window's readings."""
    config = model.config
    touching = FirstContacts(TouchingPins(tips_m, xy_m, model.delta_m), model.tip_height_m)  # shorter pegs later
    pin_xy_S = model.nominal_pin_xy_m + pin_offsets_m
    f = config.contact_force_N * LoadWeights(config, pin_xy_S, touching)
    wrench = np.zeros((len(xy_m), 6))
    wrench[:, 2] = -f.sum(axis=-1)
    wrench[:, 3] = np.sum(f * pin_xy_S[..., 1], axis=-1)
    wrench[:, 4] = np.sum(f * pin_xy_S[..., 0], axis=-1)
    scale = 1.0 / np.sqrt(WindowReadings(config))
    noise: np.ndarray = rng.standard_normal((len(xy_m), 6)) * np.repeat([config.force_noise_N, config.torque_noise_Nm], 3) * scale
    return wrench + noise


class AttemptVectorEnv(VectorEnv):
    """num_envs tasks stepped together in numpy; resets the ended ones on the next step
    (Gymnasium's next-step autoreset). Tasks and sensor noise are drawn in batches from
    the environment's generator, so a seed reproduces them (but not AttemptEnv's sequence
    of tasks)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        num_envs: int = 16,
        scenario: str | Path | Scenario = DEFAULT_SCENARIO,
        overrides=(),
        max_attempts: int = 20,
        max_offset_m: float = DEFAULT_MAX_OFFSET_M,
        max_yaw_rad: float | None = None,
    ):
        self.num_envs = num_envs
        self._scenario = _LoadScenario(scenario, tuple(overrides))
        self.max_attempts, self.max_offset_m = max_attempts, max_offset_m
        self.max_yaw_rad = _YawBound(self._scenario, max_yaw_rad)
        self.single_action_space = ActionSpace(max_offset_m, self.max_yaw_rad)
        self.single_observation_space = ObservationSpace(max_attempts, max_offset_m, self.max_yaw_rad)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        s = self._scenario
        self._delta_m = pin_tolerances_m(s.component, s.board)
        self._wrench_model = TaskWrenchModel.FromComponent(s.pim.contact, s.component, self._delta_m)
        self._readings = WindowReadings(s.pim.contact)
        self._num_pins = s.component.num_pins
        n, k, p = num_envs, max_attempts, self._num_pins
        self._offsets_m = np.zeros((n, p, 2))
        self._tips_m = np.zeros((n, p, 2))
        # With the yaw action: the pins p_k + d_k in S and the true holes e + R(phi) p_k in
        # the perceived board frame, and the board errors (e, phi) (Task's).
        self._nominal_m = s.component.nominal_pin_xy_m()
        self._pins_m = np.zeros((n, p, 2))
        self._holes_m = np.zeros((n, p, 2))
        self._board_error_m = np.zeros((n, 2))
        self._board_yaw_rad = np.zeros(n)
        self._failed_yaw = np.zeros((n, k))
        self._failed = np.zeros((n, k, 2))
        self._mask = np.zeros((n, k), dtype=np.int8)
        self._wrench_G = np.zeros((n, k, 6))
        self._cop_m = np.zeros((n, k, 2))
        self._normal_force_N = np.zeros((n, k))
        self._attempts = np.zeros(n, dtype=np.int64)
        self._ended = np.zeros(n, dtype=bool)
        self._rng = np.random.default_rng()

    def _draw(self, which: np.ndarray) -> None:
        """New tasks for the envs in `which` (bool (n,)), as sample_instance draws them."""
        m, s = int(which.sum()), self._scenario
        if m == 0:
            return
        instance = s.instance
        if instance.pin_offsets_m:
            offsets = np.broadcast_to(
                np.asarray(instance.pin_offsets_m, float).reshape(self._num_pins, 2), (m, self._num_pins, 2)
            )
        elif instance.sample_defects:
            offsets = s.defects.sample_pin_offsets_m(self._num_pins, self._rng, size=m)
        else:
            offsets = np.zeros((m, self._num_pins, 2))
        if instance.perception_error_m:
            error = np.broadcast_to(np.asarray(instance.perception_error_m, float).reshape(2), (m, 2))
        elif instance.sample_perception_error:
            error = s.perception.sample_error_m(self._rng, size=m)
        else:
            error = np.zeros((m, 2))
        # Task.FromInstance: board error = -perception error; tips d_k - e = d_k + perception error.
        self._offsets_m[which] = offsets
        self._tips_m[which] = offsets + error[:, None, :]
        if self.max_yaw_rad > 0:
            if instance.perception_yaw_error_rad:
                theta = np.full(m, float(instance.perception_yaw_error_rad[0]))
            elif instance.sample_perception_error:
                theta = self._rng.standard_normal(m) * s.perception.sigma_yaw_rad
            else:
                theta = np.zeros(m)
            # Task.FromInstance with yaw: phi = -theta, e = -R(phi) eps.
            phi = -theta
            e = -rotate_xy(error, phi)
            self._board_yaw_rad[which], self._board_error_m[which] = phi, e
            self._pins_m[which] = self._nominal_m + offsets
            self._holes_m[which] = e[:, None, :] + rotate_xy(
                np.broadcast_to(self._nominal_m, (m, *self._nominal_m.shape)), phi[:, None]
            )
        for history in (self._failed, self._failed_yaw, self._mask, self._wrench_G, self._cop_m, self._normal_force_N):
            history[which] = 0
        self._attempts[which] = 0
        self._ended[which] = False

    def _observations(self) -> dict:
        yaw = {"failed_yaw_rad": self._failed_yaw.copy()} if self.max_yaw_rad > 0 else {}
        return {
            "failed_offsets_m": self._failed.copy(),
            **yaw,
            "failed_mask": self._mask.copy(),
            "contact_mask": self._mask.copy(),  # every failure here has its wrench
            "contact_wrench_G": self._wrench_G.copy(),
            "contact_readings": self._mask.astype(np.int64) * self._readings,
            "contact_cop_m": self._cop_m.copy(),
            "contact_normal_force_N": self._normal_force_N.copy(),
            "tolerance_m": np.full((self.num_envs, 1), float(np.min(self._delta_m))),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._draw(np.ones(self.num_envs, dtype=bool))
        return self._observations(), {}

    def step(self, actions):
        offsets = np.asarray(actions["offset_m"], dtype=np.float64)
        give_up = np.asarray(actions["give_up"])
        n = self.num_envs
        if offsets.shape != (n, 2):
            raise ValueError(f"actions.offset_m: shape {offsets.shape}: expected ({n}, 2) numbers in m")
        bad = ~np.all(np.isfinite(offsets) & (np.abs(offsets) <= self.max_offset_m), axis=1)
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"actions.offset_m[{i}]: {offsets[i].tolist()}: expected finite numbers in "
                f"[-{self.max_offset_m:g}, {self.max_offset_m:g}] m"
            )
        if give_up.shape != (n,) or not np.all((give_up == 0) | (give_up == 1)):
            raise ValueError(f"actions.give_up: {give_up.tolist()}: expected ({n},) values 0 or 1")
        yaw = self.max_yaw_rad > 0
        if yaw:
            theta = np.asarray(actions["yaw_rad"], dtype=np.float64).reshape(-1) if "yaw_rad" in actions else None
            if theta is None or theta.shape != (n,):
                got = "missing" if theta is None else f"shape {theta.shape}"
                raise ValueError(f"actions.yaw_rad: {got}: expected ({n}, 1) numbers in rad")
            bad = ~(np.isfinite(theta) & (np.abs(theta) <= self.max_yaw_rad))
            if np.any(bad):
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"actions.yaw_rad[{i}]: {float(theta[i])!r}: expected a finite number in "
                    f"[-{self.max_yaw_rad:g}, {self.max_yaw_rad:g}] rad"
                )
        resetting = self._ended.copy()
        self._draw(resetting)
        active = ~resetting
        giving_up = active & (give_up == 1)
        trying = active & ~giving_up
        if yaw:  # components.tip_errors_m: xy + R(theta)(p_k + d_k) - (e + R(phi) p_k)
            d = offsets[:, None, :] + rotate_xy(self._pins_m, theta[:, None]) - self._holes_m
        else:
            d = offsets[:, None, :] + self._tips_m
        inside = np.all(np.sum(d * d, axis=-1) <= self._delta_m * self._delta_m, axis=-1)
        success = trying & inside
        rewards = np.where(trying, -TRIAL_WEIGHT, 0.0)
        self._attempts += trying
        failed = trying & ~inside
        rows = np.flatnonzero(failed)
        if len(rows):
            k = self._attempts[rows] - 1
            self._failed[rows, k] = offsets[rows]
            self._mask[rows, k] = 1
            if yaw:  # TaskWrenchModel.wrench of a turned pose: the tip errors at offset 0
                self._failed_yaw[rows, k] = theta[rows]
                tips, xy = d[rows], np.zeros((len(rows), 2))
            else:
                tips, xy = self._tips_m[rows], offsets[rows]
            wrench = ClipWrench(SimulateWrenches(self._wrench_model, self._offsets_m[rows], tips, xy, self._rng))
            cop, fz = CentresOfPressure(wrench, self._wrench_model.lever_arm_m)
            self._wrench_G[rows, k] = wrench
            self._cop_m[rows, k], self._normal_force_N[rows, k] = ClipCop(cop), fz
        exhausted = failed & (self._attempts == self.max_attempts)
        rewards -= FAILURE_PENALTY * exhausted
        if np.any(giving_up):
            for i in np.flatnonzero(giving_up):
                if yaw:  # some (x, y, theta) inserts
                    task = Task(self._offsets_m[i], self._board_error_m[i], float(self._board_yaw_rad[i]), self._nominal_m)
                else:
                    task = Task(self._tips_m[i], np.zeros(2))  # tips relative to the true holes
                if task.insertable(self._delta_m, turn=yaw):
                    rewards[i] -= FAILURE_PENALTY
        terminated = success | giving_up | exhausted
        self._ended = terminated
        infos = {"success": success, "attempts": self._attempts.copy()}
        return self._observations(), rewards, terminated, np.zeros(n, dtype=bool), infos
