"""The project's adaptation policies (PIM and its baselines) as agents of the environments,
and a runner of the standard benchmark through `Attempt-v0`."""

from typing import Any

import numpy as np

from drake_insert.episode.tasks import SampleTasks
from drake_insert.gym.spaces import ObservedPose, ObservedWrench
from drake_insert.systems.pim.api import AdaptationPolicy


class PolicyAgent:
    """Acts with an AdaptationPolicy: each new failure in the observation goes to
    report_failure with its contact observation (the averaged wrench, when the observation
    has one; PIM with contact feedback conditions on it, the baselines ignore it), then
    propose() is the action (its give-up flag included). In an environment with the yaw
    action (its observation has failed_yaw_rad) each failure is reported as the pose
    (x, y, theta) when turned (spaces.ObservedPose, as RunTask reports it) and the
    proposal's yaw is the action's."""

    def __init__(self, policy: AdaptationPolicy):
        self.policy = policy
        self._seen = 0

    def reset(self, seed: int) -> None:
        self.policy.reset(seed)
        self._seen = 0

    def act(self, observation: dict) -> dict[str, Any]:
        failures = int(observation["failed_mask"].sum())
        for k in range(self._seen, failures):
            self.policy.report_failure(ObservedPose(observation, k), ObservedWrench(observation, k))
        self._seen = failures
        proposal = self.policy.propose()
        action = {"offset_m": np.asarray(proposal.xy_m, dtype=np.float64), "give_up": int(proposal.uninsertable)}
        if "failed_yaw_rad" in observation:
            action["yaw_rad"] = np.array([float(proposal.yaw_rad)])
        elif proposal.yaw_rad != 0.0:
            raise ValueError(
                f"proposal.yaw_rad: {proposal.yaw_rad!r}: expected 0: the environment has no yaw action "
                "(make it for a scenario with perception.sigma_yaw_rad > 0)"
            )
        return action


def RunBenchmarkThroughEnv(env, policy: AdaptationPolicy, scenario, num_tasks: int, seed: int) -> list[dict]:
    """pim-bench's tasks (SampleTasks(scenario, num_tasks, seed)), policy seeds and sensor
    noise streams, played through the environment: [{success, attempts, gave_up, return}]
    per task."""
    tasks = SampleTasks(scenario, num_tasks, seed)
    task_seeds = [int(np.random.SeedSequence([seed, i]).generate_state(1)[0]) for i in range(num_tasks)]
    agent, rows = PolicyAgent(policy), []
    for task, task_seed in zip(tasks, task_seeds, strict=True):
        observation, info = env.reset(options={"task": task, "noise_seed": task_seed})
        agent.reset(task_seed)
        total, done = 0.0, False
        while not done:
            observation, reward, terminated, truncated, info = env.step(agent.act(observation))
            total += reward
            done = terminated or truncated
        rows.append({"success": info["success"], "attempts": info["attempts"], "gave_up": info["gave_up"], "return": total})
    return rows
