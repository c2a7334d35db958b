"""Scores params files on held-out full-physics episodes: the `all` phase's objective
(eq. 5; sockets whose perceived pose collides but that can be inserted) on sockets drawn
from a task seed the learner never saw, the same sockets and policy seeds for every file.
Prints each file's mean reward ± standard error over the episodes, and its paired
difference from the first file (same socket, same seeds) ± the standard error of that
difference; --json keeps every episode's numbers.

    .venv/bin/python tools/heldout_episodes.py A.yaml B.yaml [--episodes 10] [--task-seed 7777]
        [--scenario scenarios/paper_cell_point.yaml] [--workers 2] [--json OUT.json]
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

from drake_insert.common.files import WriteAtomically
from drake_insert.common.validation import ScenarioError
from drake_insert.learning.executors import MakeExecutor
from drake_insert.learning.objectives import EpisodeObjective
from drake_insert.parameters import Defaults, LoadParams
from drake_insert.scenario import FAST_SCENARIO

KEYS = (
    "reward",
    "success",
    "attempts",
    "collisions",
    "insertion_time_s",
    "max_sensor_force_N",
    "max_contact_force_N",
    "sim_time_s",
    "wall_time_s",
)


def Episode(objective: EpisodeObjective, params: dict, seed: int, k: int) -> dict:
    report = objective.episode(params, seed, k)
    return {key: report[key] for key in KEYS}


def MeanAndError(values) -> tuple[float, float]:
    """Mean and standard error of the mean (sample sd / sqrt(n))."""
    values = np.asarray(values, float)
    se = float(np.std(values, ddof=1) / math.sqrt(len(values))) if len(values) > 1 else math.nan
    return float(np.mean(values)), se


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("params", nargs="+", help="params files (e.g. best_params.yaml); 'defaults' for Table I")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--task-seed", type=int, default=7777)
    parser.add_argument("--seed", type=int, default=0, help="policy seeds")
    parser.add_argument("--scenario", default=str(FAST_SCENARIO))
    parser.add_argument("--workers", type=int, default=1, help="process pool workers (1: in this process)")
    parser.add_argument("--json", help="write every episode's numbers and the comparison here")
    args = parser.parse_args()
    if args.episodes < 2:
        print("error: --episodes: expected an integer >= 2 (a standard error needs two)", file=sys.stderr)
        sys.exit(2)
    objective = EpisodeObjective(args.scenario, feasible=False, num_episodes=args.episodes, task_seed=args.task_seed)
    try:  # every file is checked before the first episode runs
        files = {name: {} if name == "defaults" else LoadParams(name) for name in args.params}
        objective.scenario()
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    jobs = [(name, k) for name in files for k in range(args.episodes)]
    start, load_start = time.monotonic(), os.getloadavg()
    results = {}
    with MakeExecutor("serial" if args.workers == 1 else "process", args.workers) as executor:
        work = [(objective, {**Defaults(), **files[name]}, args.seed, k) for name, k in jobs]
        for index, row in executor.map(Episode, work):
            results[jobs[index]] = row
    wall_s = time.monotonic() - start
    first = next(iter(files))
    summary = {}
    for name in files:
        rows = [results[(name, k)] for k in range(args.episodes)]
        rewards = [r["reward"] for r in rows]
        mean, se = MeanAndError(rewards)
        diff, diff_se = MeanAndError(np.subtract(rewards, [results[(first, k)]["reward"] for k in range(args.episodes)]))
        summary[name] = {
            "mean_reward": mean,
            "se_reward": se,
            "sd_reward": float(np.std(rewards, ddof=1)),
            f"paired_difference_from_{first}": diff,
            "paired_difference_se": diff_se,
            "failures": sum(not r["success"] for r in rows),
            "mean_attempts": float(np.mean([r["attempts"] for r in rows])),
            "mean_collisions": float(np.mean([r["collisions"] for r in rows])),
            "mean_insertion_time_s": float(np.mean([r["insertion_time_s"] for r in rows])),
            "mean_sensor_force_N": float(np.mean([r["max_sensor_force_N"] for r in rows])),
            "episodes": rows,
        }
        print(
            f"{name}: reward {mean:.2f} ± {se:.2f} (se), vs {first} {diff:+.2f} ± {diff_se:.2f}, "
            f"{summary[name]['failures']} failed, {summary[name]['mean_attempts']:.2f} attempts, "
            f"{summary[name]['mean_collisions']:.2f} collisions"
        )
    print(f"wall time {wall_s:.0f} s, load average {load_start[0]:.1f} -> {os.getloadavg()[0]:.1f}")
    if args.json:
        output = {
            "command": {k: v for k, v in vars(args).items() if k != "json"},
            "wall_time_s": wall_s,
            "load_average_start": list(load_start),
            "load_average_end": list(os.getloadavg()),
            "files": summary,
        }
        WriteAtomically(args.json, (json.dumps(output, indent=2) + "\n").encode())


if __name__ == "__main__":
    main()
