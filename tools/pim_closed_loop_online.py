"""PIM's online prior update in the closed loop: full-physics episodes in sequence, each
built with the policy the previous one returned (EpisodeResult.policy), so the successes
SIA reports through the diagram re-estimate Σ across tasks. Prints one row per episode
(outcome, attempts, Σ after it) and writes them.

    .venv/bin/python tools/pim_closed_loop_online.py [--scenario scenarios/paper_cell_point.yaml]
        [--episodes 20] [--start-mm 0.3] [--seed 0] [--json docs/figures/pim_closed_loop_online.json]
"""

import argparse
import json
import sys

import numpy as np

from drake_insert.common.files import WriteAtomically
from drake_insert.episode.run import RunEpisode
from drake_insert.scenario import FAST_SCENARIO, LoadScenario
from drake_insert.systems.pim.factory import MakePolicy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(FAST_SCENARIO))
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--start-mm", type=float, default=0.3, help="PIM's starting Σ (the camera is the scenario's)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    if args.episodes < 1 or not args.start_mm > 0:
        print("error: --episodes: expected >= 1; --start-mm: expected > 0", file=sys.stderr)
        sys.exit(2)
    start = args.start_mm * 1e-3
    scenario = LoadScenario(args.scenario, [f"pim.sigma_x_m={start}", f"pim.sigma_y_m={start}", "pim.prior_update=online"])
    policy = MakePolicy("pim", scenario, scenario.pim)
    rows = []
    print("| episode | success | attempts | collisions | Σ after (mm) |")
    print("|---|---|---|---|---|")
    for i in range(args.episodes):
        result = RunEpisode(scenario, seed=args.seed + i, policy=policy)
        policy = result.policy
        r = result.report
        sigma = np.asarray(policy.sigma_xy_m, float)
        rows.append(
            {
                "episode": i,
                "success": r["success"],
                "attempts": r["attempts"],
                "collisions": r["collisions"],
                "inserted_xy_m": r["attempted_xy_m"][-1] if r["success"] else None,
                "sigma_after_m": sigma.tolist(),
            }
        )
        print(f"| {i} | {r['success']} | {r['attempts']} | {r['collisions']} | {np.round(sigma * 1e3, 4).tolist()} |", flush=True)
    summary = {
        "successes": int(sum(r["success"] for r in rows)),
        "episodes": len(rows),
        "camera_sigma_m": [scenario.perception.sigma_x_m, scenario.perception.sigma_y_m],
        "start_sigma_m": start,
        "final_sigma_m": rows[-1]["sigma_after_m"],
    }
    print(json.dumps(summary))
    if args.json:
        out = {"scenario": args.scenario, "seed": args.seed, "summary": summary, "episodes": rows}
        WriteAtomically(args.json, (json.dumps(out, indent=1) + "\n").encode())


if __name__ == "__main__":
    main()
