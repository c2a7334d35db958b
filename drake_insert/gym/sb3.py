"""A Stable-Baselines3 adaptation policy on `drake_insert/Attempt-v0` (the optional `rl`
extra; docs/GYM.md): the flat spaces SB3's MLP policies take, the training run, and the
trained model as an AdaptationPolicy that pim-bench plays (`--policy sb3:PATH`).

SB3 takes Box actions, not Attempt-v0's Dict, so `FlatAttemptEnv` maps
  action a in [-1, 1]^3  ->  offset_m = scale_m * a[:2], give_up = a[2] > 0
and flattens the observation into one vector (FlatObservation): the failed offsets over
scale_m, the failure mask, the contact observations' CoPs over COP_SCALE_M and their
normal forces over the model's contact force (the wrench itself, of which they are a
function, is left out), and the attempts made over max_attempts. Rewards are eq. (6)'s
over 100 (the failure penalty is 1), a scale PPO's value function learns well.

`Sb3Policy` keeps the same padded history (spaces.FailureHistory) from report_failure,
so pim-bench's tasks reach the network as the environment's observations do.
"""

import math
import time
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from drake_insert.cell.components import tolerance_m
from drake_insert.cell.contact_observation import AveragedWrench, ContactModelConfig, lever_arm_m
from drake_insert.common.validation import Check
from drake_insert.gym.attempt import AttemptEnv
from drake_insert.gym.spaces import MAX_COP_M, MAX_FORCE_N, FailureHistory
from drake_insert.scenario import Scenario
from drake_insert.systems.pim.api import Proposal

DEFAULT_SCALE_M = 0.001  # the action's offset range: 5 tolerances, 10 sigmas of the camera
COP_SCALE_M = 0.005  # CoPs are within the pin grid (DIP-8: 7.6 x 2.5 mm)
REWARD_SCALE = 0.01


def FlatObservation(obs: dict[str, np.ndarray], scale_m: float, contact_force_N: float) -> np.ndarray:
    """The network's input (see the module), float32 (6 max_attempts + 1,)."""
    k = len(obs["failed_mask"])
    mask = obs["failed_mask"].astype(np.float32)
    parts: list[np.ndarray] = [
        (obs["failed_offsets_m"] / scale_m).ravel(),
        mask,
        (obs["contact_cop_m"] / COP_SCALE_M).ravel(),
        obs["contact_normal_force_N"] / contact_force_N,
        np.array([mask.sum() / k]),
    ]
    return np.concatenate(parts).astype(np.float32)


def FlatAction(action: np.ndarray, scale_m: float) -> dict[str, Any]:
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(3), -1.0, 1.0)
    return {"offset_m": scale_m * a[:2], "give_up": int(a[2] > 0.0)}


class FlatAttemptEnv(gymnasium.Wrapper):
    """Attempt-v0 with SB3's spaces (see the module)."""

    def __init__(self, env: AttemptEnv, scale_m: float = DEFAULT_SCALE_M):
        super().__init__(env)
        Check(0 < scale_m <= env.max_offset_m, "scale_m", scale_m, f"in (0, {env.max_offset_m:g}] m")
        Check(
            env.max_yaw_rad == 0.0,
            "perception.sigma_yaw_rad",
            env.scenario.perception.sigma_yaw_rad,
            "expected 0: the flat SB3 spaces are (x, y, give-up), without the yaw action",
        )
        self.scale_m = scale_m
        self.contact_force_N = env.scenario.pim.contact.contact_force_N
        k = env.max_attempts
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)
        bounds = [
            np.full(2 * k, env.max_offset_m / scale_m),
            np.ones(k),
            np.full(2 * k, MAX_COP_M / COP_SCALE_M),
            np.full(k, MAX_FORCE_N / self.contact_force_N),
            np.ones(1),
        ]
        high = np.concatenate(bounds).astype(np.float32)
        low = np.concatenate([-bounds[0], 0 * bounds[1], -bounds[2], -bounds[3], 0 * bounds[4]]).astype(np.float32)
        self.observation_space = gymnasium.spaces.Box(low, high, (6 * k + 1,), np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return FlatObservation(obs, self.scale_m, self.contact_force_N), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(FlatAction(action, self.scale_m))
        return FlatObservation(obs, self.scale_m, self.contact_force_N), REWARD_SCALE * reward, terminated, truncated, info


class Sb3Policy:
    """A saved SB3 model as an AdaptationPolicy (deterministic actions). It rebuilds the
    environment's observation from the failures reported to it (with their wrenches, when
    pim-bench runs with contact feedback)."""

    def __init__(self, path: str | Path, scenario: Scenario, max_attempts: int = 20, scale_m: float = DEFAULT_SCALE_M):
        from stable_baselines3 import PPO

        self.model = PPO.load(str(path), device="cpu")
        c = scenario.component
        self._contact: ContactModelConfig = scenario.pim.contact
        self._tolerance_m = tolerance_m(c, scenario.board)
        self._lever_arm_m = lever_arm_m(c.pin_length_m, c.body_size_m[2])
        self.max_attempts, self.scale_m = max_attempts, scale_m
        self.reset(0)

    def reset(self, seed: int) -> None:
        self._history = FailureHistory(self.max_attempts, self._tolerance_m, self._lever_arm_m)

    def report_failure(self, xy_m: np.ndarray, wrench: AveragedWrench | None = None) -> None:
        if self._history.count >= self.max_attempts:
            return
        xy = np.asarray(xy_m, float).reshape(-1)[:2]  # its own proposals are never turned: no theta
        if wrench is None:
            self._history.add(xy)
        else:
            self._history.add(xy, wrench.wrench_G, wrench.readings(self._contact))

    def propose(self) -> Proposal:
        obs = FlatObservation(self._history.observation(), self.scale_m, self._contact.contact_force_N)
        action, _ = self.model.predict(obs, deterministic=True)
        a = FlatAction(action, self.scale_m)
        return Proposal(xy_m=a["offset_m"], success_probability=math.nan, uninsertable=bool(a["give_up"]))


def TrainPpo(
    scenario: Scenario,
    out: str | Path,
    budget_s: float,
    seed: int = 0,
    num_envs: int = 8,
    max_steps: int = 10_000_000,
    log=print,
) -> dict[str, Any]:
    """PPO (SB3's defaults, an MLP of 2 x 64) on FlatAttemptEnv for budget_s of wall time
    or max_steps env steps, whichever ends first; saves the model to `out` (.zip) and
    returns the run's figures (steps, wall time, the mean episode return of the last
    rollouts)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    vec = make_vec_env(lambda: FlatAttemptEnv(AttemptEnv(scenario)), n_envs=num_envs, seed=seed)
    model = PPO("MlpPolicy", vec, seed=seed, device="cpu", n_steps=256, batch_size=256, verbose=0)
    start = time.perf_counter()
    curve: list[tuple[int, float, float]] = []

    class _Budget(BaseCallback):
        def _on_step(self) -> bool:
            return time.perf_counter() - start < budget_s

        def _on_rollout_end(self) -> None:
            returns = [e["r"] for e in self.model.ep_info_buffer or ()]
            if returns:
                curve.append((self.num_timesteps, time.perf_counter() - start, float(np.mean(returns)) / REWARD_SCALE))
                if len(curve) % 20 == 0:
                    log(f"steps {self.num_timesteps}  {curve[-1][1]:.0f} s  mean return {curve[-1][2]:.2f}")

    model.learn(total_timesteps=max_steps, callback=_Budget())
    model.save(str(out))
    return {
        "algorithm": "PPO",
        "steps": int(model.num_timesteps),
        "wall_s": time.perf_counter() - start,
        "num_envs": num_envs,
        "seed": seed,
        "curve": [{"steps": s, "wall_s": w, "mean_return": r} for s, w, r in curve],
    }
