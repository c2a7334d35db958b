"""The breakdowns docs/SAFETY.md gives beside a campaign's summary, from its per-episode JSON
(`drake-insert campaign --json`): successes by injected fault, how episodes ended, where the
simulated time went, and every stretch above the threshold SIA did not alarm on.

    python tools/campaign_breakdown.py docs/figures/campaign_fast_dynamics1000.json \
        --json docs/figures/campaign_fast_dynamics1000_breakdown.json
"""

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from drake_insert.common.files import WriteAtomically


def Breakdown(rows: list[dict]) -> dict:
    ran = [r for r in rows if not r["uncaught_exception"]]

    def ended(r: dict) -> str:
        return "success" if r["success"] else (r["reason"].split(":")[0] or "other")

    sim_by_end: Counter = Counter()
    for r in ran:
        sim_by_end[ended(r)] += r["sim_time_s"]
    without_fault = [r for r in ran if not r["faults"]]
    with_ft = [r for r in ran if "ft_sensor" in r["faults"]]
    return {
        "episodes": len(rows),
        "successes_without_injected_fault": [sum(r["success"] for r in without_fault), len(without_fault)],
        "successes_with_ft_fault": [sum(r["success"] for r in with_ft), len(with_ft)],
        "ended_by": dict(Counter(ended(r) for r in ran)),
        "sim_time_s_by_end": {k: round(v, 3) for k, v in sim_by_end.items()},
        "sim_time_s_total": round(sum(r["sim_time_s"] for r in ran), 3),
        "sim_time_s_uninsertable": round(sum(r["sim_time_s"] for r in ran if not r["insertable"]), 3),
        "wall_time_s_sum_over_workers": round(sum(r["wall_time_s"] for r in ran), 1),
        # A wall-clock policy deadline the machine's load broke, not an injected fault.
        "policy_timeouts_without_injected_policy_fault": sum(
            "timed out" in r["reason"] and "policy" not in r["faults"] for r in ran
        ),
        "unalarmed_stretches": [
            {"seed": r["seed"], "faults": r["faults"], **s} for r in ran for s in r.get("unalarmed_stretches", [])
        ],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("campaign_json")
    parser.add_argument("--json", required=True)
    args = parser.parse_args()
    breakdown = Breakdown(json.loads(Path(args.campaign_json).read_text())["episodes"])
    print(json.dumps(breakdown, indent=2))
    WriteAtomically(args.json, (json.dumps(breakdown, indent=2) + "\n").encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
