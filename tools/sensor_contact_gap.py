"""How closely an ideal F/T sensor at the weld reads the pin-board force while SIA aligns and
inserts (the basis of metrics.DETECTION_TOLERANCE_N): campaign episodes on the fast cell with
their drawn dynamics, Table I values and perception error, but no injected fault (no bias,
noise or dropout), compared sample by sample where the true force is near the threshold.

    python tools/sensor_contact_gap.py --episodes 8 --json docs/figures/sensor_contact_gap.json
"""

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from drake_insert.common.files import WriteAtomically
from drake_insert.episode.metrics import DETECTION_TOLERANCE_N
from drake_insert.episode.run import RunEpisode
from drake_insert.experiments.campaign import CampaignSeeds, DrawCase, DrawDynamics
from drake_insert.scenario import FAST_SCENARIO, LoadScenario
from drake_insert.systems.sia import Mode

UNDETECTED_SEED = 2594430149  # the fast-cell campaign's one missed alarm (docs/SAFETY.md)


def Gap(seed: int, max_sim_time_s: float) -> dict:
    """One episode's largest |F_true| - |F_sensor| (N) where 1 N <= |F_true| <= 3 N, aligning or inserting."""
    case = DrawCase(seed)
    dynamics, _ = DrawDynamics(seed, LoadScenario(FAST_SCENARIO))
    scenario = LoadScenario(FAST_SCENARIO, [f"episode.max_sim_time_s={max_sim_time_s}", *dynamics])
    scenario = dataclasses.replace(
        scenario, instance=dataclasses.replace(scenario.instance, perception_error_m=case.perception_error_m)
    )
    result = RunEpisode(scenario, params=case.params, seed=seed)
    truth = np.linalg.norm(result.contact_force_W, axis=1)
    sensor = np.linalg.norm(result.tared_wrench[:, :3], axis=1)
    near = (truth >= 1.0) & (truth <= 3.0) & np.isin(result.mode, [Mode.ALIGN, Mode.INSERT])
    gap = truth[near] - sensor[near]
    return {
        "seed": seed,
        "samples_near_threshold": int(near.sum()),
        "max_truth_minus_sensor_N": float(gap.max()) if near.any() else None,
        "max_abs_gap_N": float(np.abs(gap).max()) if near.any() else None,
        "collisions_occurred": result.report["collisions_occurred"],
        # SIA's missed alarms, each with the largest sensor reading while it lasted.
        "unalarmed_stretches": [
            {**s, "sensor_peak_N": float(sensor[(result.times_s >= s["start_s"]) & (result.times_s <= s["end_s"])].max())}
            for s in result.report["unalarmed_stretches"]
        ],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8, help="campaign episodes of seed 1 (plus the undetected one)")
    parser.add_argument("--max-sim-time", type=float, default=30.0)
    parser.add_argument("--json", required=True)
    args = parser.parse_args()
    rows = []
    for seed in [UNDETECTED_SEED, *CampaignSeeds(1, args.episodes)]:
        rows.append(Gap(seed, args.max_sim_time))
        print(json.dumps(rows[-1]), flush=True)
    gaps = [r["max_abs_gap_N"] for r in rows if r["max_abs_gap_N"] is not None]
    summary = {
        "episodes": len(rows),
        "episodes_with_samples": len(gaps),
        "samples_near_threshold": sum(r["samples_near_threshold"] for r in rows),
        "max_abs_gap_N": max(gaps),
        "detection_tolerance_N": DETECTION_TOLERANCE_N,
    }
    print(json.dumps(summary))
    WriteAtomically(args.json, (json.dumps({"summary": summary, "episodes": rows}, indent=2) + "\n").encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
