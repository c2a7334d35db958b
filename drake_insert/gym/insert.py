"""`drake_insert/Insert-v0`: the full insertion diagram (station + SIA + OCCT, full physics)
with the agent in PIM's place.

The agent acts where PIM acts: at the start of the episode and after each failed attempt
(SIA detected a collision and lifts), it gives the next insertion offset or gives up (the
spaces of spaces.py, the observation as in Attempt-v0, each failure with the tared wrench
SIA averaged before the lift, the one the diagram's PIM conditions on). Between decisions the same
Simulator as RunEpisode's runs the diagram: a step advances it to the next decision or to
the episode's end. Reward: eq. (5) of the episode (RunEpisode's report["reward"]) on the
last step, 0 before; terminated when SIA ended the episode and the arm is at rest,
truncated at the scenario's sim-time limit. docs/GYM.md says why this is a thin
gymnasium.Env and not pydrake.gym.DrakeGymEnv.

reset(seed=...) draws the episode seed (the component instance, the diagram's noise) from
the environment's generator; options={"episode_seed": s} sets it (the episode of
RunEpisode(scenario, seed=s)), options={"log_path": p} writes the episode's MCAP log.

With a board yaw error in the scenario (perception.sigma_yaw_rad > 0) the action has the
yaw too, as Attempt-v0's: SIA carries it into every goal of the attempt and OCCT turns the
socket to it; the observation has each failure's yaw (SIA's report of it).
"""

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_insert.cell.components import tolerance_m
from drake_insert.cell.contact_observation import AveragedWrench, lever_arm_m
from drake_insert.episode.run import BuildInsertionDiagram, EpisodeEnded, InsertionDiagram, MakeRecorder, ReportEpisode
from drake_insert.gym.attempt import DEFAULT_MAX_OFFSET_M, _LoadScenario, _YawBound
from drake_insert.gym.spaces import ActionSpace, CheckAction, FailureHistory, ObservationSpace
from drake_insert.scenario import FAST_SCENARIO, Scenario
from drake_insert.systems.mcap_logger import McapRecorder
from drake_insert.systems.pim.api import Proposal


class _Mailbox:
    """The agent's latest action (its pose (x, y) or (x, y, theta), and the give-up),
    shared by every copy of the policy (the policy system deep-copies its policy at each
    update)."""

    def __init__(self) -> None:
        self.action: tuple[np.ndarray, bool] | None = None
        self.last: tuple[np.ndarray, bool] = (np.zeros(2), False)

    def __deepcopy__(self, memo: dict[int, Any]) -> "_Mailbox":
        return self


@dataclass
class _AgentPolicy:
    """The AdaptationPolicy in the diagram: proposes the agent's action. After SIA's last
    allowed failure SIA ends the episode without using a proposal, and the agent is not
    asked: the previous action stands in."""

    mailbox: _Mailbox

    def reset(self, seed: int) -> None:
        pass

    def propose(self) -> Proposal:
        action = self.mailbox.action if self.mailbox.action is not None else self.mailbox.last
        self.mailbox.last, self.mailbox.action = action, None
        pose, give_up = action
        yaw = float(pose[2]) if len(pose) > 2 else 0.0
        return Proposal(xy_m=pose[:2].copy(), success_probability=float("nan"), uninsertable=give_up, yaw_rad=yaw)

    def report_failure(self, xy_m: np.ndarray, wrench: AveragedWrench | None = None) -> None:
        pass


class InsertEnv(gymnasium.Env):
    """See the module. scenario: a scenario file or Scenario (default: the fast cell,
    scenarios/paper_cell_point.yaml), overrides: `field=value` strings as in `--set`."""

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        scenario: str | Path | Scenario = FAST_SCENARIO,
        overrides=(),
        max_offset_m: float = DEFAULT_MAX_OFFSET_M,
        max_yaw_rad: float | None = None,
    ):
        self._scenario = _LoadScenario(scenario, tuple(overrides))
        self.max_attempts = self._scenario.sia.max_failures
        self.max_offset_m = max_offset_m
        self.max_yaw_rad = _YawBound(self._scenario, max_yaw_rad)
        self.action_space = ActionSpace(max_offset_m, self.max_yaw_rad)
        self.observation_space = ObservationSpace(self.max_attempts, max_offset_m, self.max_yaw_rad)
        self._delta_m = tolerance_m(self._scenario.component, self._scenario.board)
        component = self._scenario.component
        self._lever_arm_m = lever_arm_m(component.pin_length_m, component.body_size_m[2])
        self._built: InsertionDiagram | None = None
        self._recorder: McapRecorder | None = None

    @property
    def built(self):
        """The episode's InsertionDiagram (None before the first reset)."""
        return self._built

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        self._close_log(error="reset before the episode ended")
        episode_seed = int(options["episode_seed"]) if "episode_seed" in options else int(self.np_random.integers(2**31 - 1))
        self._mailbox = _Mailbox()
        self._built = BuildInsertionDiagram(self._scenario, seed=episode_seed, policy=_AgentPolicy(self._mailbox))
        self._simulator = Simulator(self._built.diagram)
        self._context = self._simulator.get_mutable_context()
        self._ended = EpisodeEnded(self._built, self._context)
        sia_context = self._built.sia.GetMyContextFromRoot(self._context)
        failed_attempt, episode = self._built.sia.GetOutputPort("failed_attempt"), self._built.sia.GetOutputPort("episode")
        self._recorder = (
            MakeRecorder(self._built, options["log_path"], config=self._scenario.log) if "log_path" in options else None
        )
        self._answered = 0  # failures the agent has answered

        def decision_pending() -> bool:
            """SIA reported a failure the agent has not answered (and may try again), with its
            wrench averaged (complete: the policy system waits for the same)."""
            if episode.Eval(sia_context).outcome != "running":
                return False
            failed = failed_attempt.Eval(sia_context)
            return failed.complete and self._answered < failed.failures < self.max_attempts

        def monitor(root_context):
            if self._recorder is not None:
                self._recorder.Record(root_context)
            if decision_pending() or self._ended():
                return EventStatus.ReachedTermination(self._built.sia, "the agent's turn or the episode's end")
            return EventStatus.Succeeded()

        self._decision_pending = decision_pending
        self._simulator.set_monitor(monitor)
        self._history = FailureHistory(self.max_attempts, self._delta_m, self._lever_arm_m, yaw=self.max_yaw_rad > 0)
        self._started = False
        self._done = False
        self._wall_s = 0.0
        return self._observation(), {"episode_seed": episode_seed}

    def _observation(self) -> dict:
        return self._history.observation()

    def step(self, action):
        if self._built is None or self._done:
            raise RuntimeError("step: the episode has ended; call reset() first")
        pose, give_up = CheckAction(action, self.max_offset_m, self.max_yaw_rad)
        self._mailbox.action = (pose, give_up)
        start = time.perf_counter()
        if not self._started:
            self._started = True
            self._simulator.Initialize()  # the policy system proposes the first action here
        else:
            self._answered += 1
        self._simulator.AdvanceTo(self._scenario.episode.max_sim_time_s)
        self._wall_s += time.perf_counter() - start
        failures = self._built.sia.GetOutputPort("failed_attempt").Eval(self._built.sia.GetMyContextFromRoot(self._context))
        if self._decision_pending():
            wrench = failures.averaged_wrench()
            xy, yaw = np.asarray(failures.xy_m, float), float(failures.yaw_rad)
            if wrench is None:
                self._history.add(xy, yaw_rad=yaw)
            else:  # the readings as PIM counts them (AveragedWrench.readings, the scenario's sensor)
                self._history.add(xy, wrench.wrench_G, wrench.readings(self._scenario.pim.contact), yaw_rad=yaw)
            return self._observation(), 0.0, False, False, {"failures": failures.failures, "sim_time_s": self._context.get_time()}
        self._done = True
        result = ReportEpisode(self._scenario, self._built, self._context, self._wall_s)
        terminated = bool(self._ended())
        self._close_log(report=result.report)
        info = {"failures": failures.failures, "sim_time_s": self._context.get_time(), "report": result.report}
        return self._observation(), float(result.report["reward"]), terminated, not terminated, info

    def _close_log(self, report: dict[str, Any] | None = None, error: str = "") -> None:
        if self._recorder is not None:
            self._recorder.Close(self._context, report, error)
            self._recorder = None

    def close(self):
        self._close_log(error="the environment was closed before the episode ended")
        super().close()
