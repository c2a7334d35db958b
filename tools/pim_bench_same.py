"""Whether two `drake-insert pim-bench --json` files have the same metrics, every key but the
computation times and the eq. (6) reward that includes them (e.g. before and after a change
that should leave PIM's results bit for bit as they were). Prints IDENTICAL or the first
differences; exit status 1 if they differ.

    .venv/bin/python tools/pim_bench_same.py BEFORE.json AFTER.json
"""

import json
import math
import sys
from pathlib import Path

TIMING_KEYS = {"t_comp_median_s", "t_comp_p95_s", "t_comp_per_task_s", "mean_reward_eq6"}


def Differences(a, b, path: str = "") -> list[str]:
    """The paths at which a and b (parsed JSON) differ, timing keys left out; nan equals nan."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            if key in TIMING_KEYS:
                continue
            if key not in a or key not in b:
                out.append(f"{path}/{key}: only in one file")
            else:
                out += Differences(a[key], b[key], f"{path}/{key}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} against {len(b)} entries"]
        return [d for i, (u, v) in enumerate(zip(a, b)) for d in Differences(u, v, f"{path}[{i}]")]
    same = a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
    return [] if same else [f"{path}: {a} against {b}"]


def main() -> None:
    if len(sys.argv) != 3:
        print("usage: pim_bench_same.py BEFORE.json AFTER.json", file=sys.stderr)
        sys.exit(2)
    try:
        a, b = (json.loads(Path(p).read_text()) for p in sys.argv[1:])
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    diffs = Differences(a, b)
    print(("IDENTICAL" if not diffs else "DIFFERENT"), sys.argv[1], sys.argv[2])
    for d in diffs[:20]:
        print("  " + d)
    sys.exit(1 if diffs else 0)


if __name__ == "__main__":
    main()
