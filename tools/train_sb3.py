"""Trains a Stable-Baselines3 PPO adaptation policy on drake_insert/Attempt-v0 within a
wall-time budget (the `rl` extra; docs/GYM.md), saves it, and writes the learning curve.

    PYTHONPATH=. nice -n 5 python tools/train_sb3.py --minutes 30 --out models/sb3_ppo_attempt.zip \
        --json docs/figures/sb3_ppo_training.json
"""

import argparse
import json

from drake_insert.gym.sb3 import TrainPpo
from drake_insert.scenario import LoadScenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0)
    parser.add_argument("--out", required=True, help="the model file (.zip)")
    parser.add_argument("--json", help="the run's figures and learning curve")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=int, default=8)
    args = parser.parse_args()
    result = TrainPpo(
        LoadScenario(), args.out, 60.0 * args.minutes, seed=args.seed, num_envs=args.envs, log=lambda s: print(s, flush=True)
    )
    print(f"trained {result['steps']} steps in {result['wall_s']:.0f} s; saved {args.out}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({**result, "command": "tools/train_sb3.py", "minutes": args.minutes, "out": args.out}, f, indent=1)


if __name__ == "__main__":
    main()
