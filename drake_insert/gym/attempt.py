"""`drake_insert/Attempt-v0`: the geometric task simulator (episode/tasks.py) as a
Gymnasium environment, the adaptation policy's problem without physics.

An episode is one task (a socket with possibly bent pins, a perception error): each step
the agent gives the next insertion offset from the perceived pose, or gives up (spaces.py);
an attempt succeeds iff every pin tip lands within the tolerance of its hole. Reward: the
terms of eq. (6) as they occur, -2 per attempt and -100 on failure (max_attempts failed
attempts) or on a false give-up (the task was insertable); PIM's computation time, the
third term, is the agent's own and not the environment's. The episode ends on success,
give-up or the last failed attempt (terminated: the budget is part of the task).

reset(seed=...) draws the task from the environment's generator (the same seed, the same
task); options={"task": Task} sets it instead (pim-bench's tasks), and
options={"overrides": ["defects.p_bend=0.5", ...]} changes the part or the regime for the
episode (any scenario field: component.*, board.*, defects.*, perception.*).

`AttemptVectorEnv` steps many tasks at once in numpy (gymnasium.make_vec's
"vector_entry_point" mode); "sync" and "async" wrap AttemptEnv as usual.
"""

from pathlib import Path

import gymnasium
import numpy as np
import yaml
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from pydrake.common.yaml import yaml_dump_typed

from drake_insert.cell.components import sample_instance, tolerance_m
from drake_insert.episode.rewards import FAILURE_PENALTY, TRIAL_WEIGHT
from drake_insert.episode.tasks import Task
from drake_insert.gym.spaces import ActionSpace, CheckAction, Observation, ObservationSpace
from drake_insert.scenario import DEFAULT_SCENARIO, ApplyOverride, LoadScenario, Scenario, ScenarioFromDict

DEFAULT_MAX_OFFSET_M = 0.002  # action bound: 10 tolerances, 20 sigmas of the camera


def _LoadScenario(scenario: str | Path | Scenario, overrides) -> Scenario:
    if isinstance(scenario, Scenario):
        return _Override(scenario, overrides) if overrides else scenario
    return LoadScenario(scenario, list(overrides))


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
    ):
        if max_attempts < 1:
            raise ValueError(f"max_attempts: {max_attempts}: expected an integer >= 1")
        self._source, self._overrides = scenario, tuple(overrides)
        self._base = _LoadScenario(scenario, self._overrides)
        self.max_attempts = max_attempts
        self.max_offset_m = max_offset_m
        self.action_space = ActionSpace(max_offset_m)
        self.observation_space = ObservationSpace(max_attempts, max_offset_m)
        self._scenario = self._base
        self._task: Task | None = None
        self._done = True

    @property
    def task(self) -> Task | None:
        return self._task

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        overrides = tuple(options.get("overrides", ()))
        self._scenario = _Override(self._base, overrides) if overrides else self._base
        s = self._scenario
        if s.perception.sigma_yaw_rad > 0 or s.instance.perception_yaw_error_rad:
            # The action is an offset (x, y) and the fast feasibility below is translation-only.
            raise ValueError("perception.sigma_yaw_rad: the gym's tasks have no board yaw error; expected 0")
        if "task" in options:
            self._task = options["task"]
        else:
            instance = sample_instance(s.component, s.defects, s.perception, s.instance, self.np_random)
            self._task = Task.FromInstance(instance, s.component.nominal_pin_xy_m())
        self._delta_m = tolerance_m(s.component, s.board)
        self._tips_m = self._task.pin_offsets_m - self._task.board_error_m  # tip k lands at xy + tips[k]
        self._failed = np.zeros((self.max_attempts, 2))
        self._mask = np.zeros(self.max_attempts, dtype=np.int8)
        self._attempts = 0
        self._done = False
        return self._observation(), {"attempts": 0}

    def _observation(self) -> dict:
        return Observation(self._failed, self._mask, self._delta_m)

    def step(self, action):
        if self._done:
            raise RuntimeError("step: the episode has ended; call reset() first")
        offset, give_up = CheckAction(action, self.max_offset_m)
        if give_up:
            self._done = True
            false_give_up = self._task.insertable(self._delta_m)
            info = {"attempts": self._attempts, "success": False, "gave_up": True, "insertable": false_give_up}
            return self._observation(), -FAILURE_PENALTY if false_give_up else 0.0, True, False, info
        self._attempts += 1
        d = offset + self._tips_m
        success = bool(np.all(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] <= self._delta_m * self._delta_m))
        reward = -TRIAL_WEIGHT
        if not success:
            self._failed[self._attempts - 1] = offset
            self._mask[self._attempts - 1] = 1
            if self._attempts == self.max_attempts:
                reward -= FAILURE_PENALTY
        self._done = success or self._attempts == self.max_attempts
        info = {"attempts": self._attempts, "success": success, "gave_up": False}
        return self._observation(), reward, self._done, False, info


class AttemptVectorEnv(VectorEnv):
    """num_envs tasks stepped together in numpy; resets the ended ones on the next step
    (Gymnasium's next-step autoreset). Tasks are drawn in batches from the environment's
    generator, so a seed reproduces them (but not AttemptEnv's sequence of tasks)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        num_envs: int = 16,
        scenario: str | Path | Scenario = DEFAULT_SCENARIO,
        overrides=(),
        max_attempts: int = 20,
        max_offset_m: float = DEFAULT_MAX_OFFSET_M,
    ):
        self.num_envs = num_envs
        self._scenario = _LoadScenario(scenario, tuple(overrides))
        self.max_attempts, self.max_offset_m = max_attempts, max_offset_m
        self.single_action_space = ActionSpace(max_offset_m)
        self.single_observation_space = ObservationSpace(max_attempts, max_offset_m)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        s = self._scenario
        self._delta_m = tolerance_m(s.component, s.board)
        self._num_pins = s.component.num_pins
        n, k = num_envs, max_attempts
        self._tips_m = np.zeros((n, self._num_pins, 2))
        self._failed = np.zeros((n, k, 2))
        self._mask = np.zeros((n, k), dtype=np.int8)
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
        self._tips_m[which] = offsets + error[:, None, :]
        self._failed[which] = 0.0
        self._mask[which] = 0
        self._attempts[which] = 0
        self._ended[which] = False

    def _observations(self) -> dict:
        return {
            "failed_offsets_m": self._failed.copy(),
            "failed_mask": self._mask.copy(),
            "tolerance_m": np.full((self.num_envs, 1), self._delta_m),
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
        resetting = self._ended.copy()
        self._draw(resetting)
        active = ~resetting
        giving_up = active & (give_up == 1)
        trying = active & ~giving_up
        d = offsets[:, None, :] + self._tips_m
        inside = np.all(np.sum(d * d, axis=-1) <= self._delta_m * self._delta_m, axis=-1)
        success = trying & inside
        rewards = np.where(trying, -TRIAL_WEIGHT, 0.0)
        self._attempts += trying
        failed = trying & ~inside
        rows = np.flatnonzero(failed)
        self._failed[rows, self._attempts[rows] - 1] = offsets[rows]
        self._mask[rows, self._attempts[rows] - 1] = 1
        exhausted = failed & (self._attempts == self.max_attempts)
        rewards -= FAILURE_PENALTY * exhausted
        if np.any(giving_up):
            for i in np.flatnonzero(giving_up):
                tips = self._tips_m[i]
                task = Task(tips, np.zeros(2))  # tips relative to the true holes
                if task.insertable(self._delta_m):
                    rewards[i] -= FAILURE_PENALTY
        terminated = success | giving_up | exhausted
        self._ended = terminated
        infos = {"success": success, "attempts": self._attempts.copy()}
        return self._observations(), rewards, terminated, np.zeros(n, dtype=bool), infos
