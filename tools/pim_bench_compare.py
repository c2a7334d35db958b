"""Two pim-bench JSONs of the same tasks side by side, with sampling errors: the rates
(success, false give-ups, non-insertable tasks given up) with the z of their difference
over the unpaired binomial standard error, and the mean attempts over successes with its
standard error from `success_within_attempts`. For a change that is not exact: are the
metrics the same within their errors?

    .venv/bin/python tools/pim_bench_compare.py A.json B.json [--policy pim]
"""

import argparse
import json
import math
import sys

import numpy as np

RATES = (  # key, denominator ("insertable" or "uninsertable")
    ("success_rate", "insertable"),
    ("false_give_up_rate", "insertable"),
    ("uninsertable_given_up_rate", "uninsertable"),
)
MEANS = ("mean_attempts_capped", "mean_attempts_success", "mean_attempts_to_give_up", "t_comp_median_s")


def Load(path: str, policy: str) -> dict:
    with open(path) as f:
        report: dict = json.load(f)["policies"][policy]
    return report


def AttemptsOverSuccesses(report: dict) -> tuple[float, float]:
    """Mean attempts over successes and its standard error, from the success curve."""
    curve = np.asarray(report["success_within_attempts"], float)
    p = np.diff(np.concatenate([[0.0], curve]))
    a = np.arange(1, len(curve) + 1)
    mass = float(p.sum())
    if mass <= 0:
        return math.nan, math.nan
    mean = float((p * a).sum() / mass)
    sd = math.sqrt(float((p * (a - mean) ** 2).sum()) / mass)
    return mean, sd / math.sqrt(mass * report["insertable_tasks"])


def Compare(a: dict, b: dict) -> list[str]:
    counts = {"insertable": a["insertable_tasks"], "uninsertable": a["num_tasks"] - a["insertable_tasks"]}
    lines = []
    for key, which in RATES:
        n = max(1, counts[which])
        pa, pb = a[key], b[key]
        se = math.sqrt((max(pa * (1 - pa), 1e-9) + max(pb * (1 - pb), 1e-9)) / n)
        lines.append(f"  {key}: {pa:.3f} -> {pb:.3f} (n {counts[which]}, z {(pb - pa) / se:+.2f})")
    for key in MEANS:
        lines.append(f"  {key}: {a[key]:.3f} -> {b[key]:.3f}")
    (ma, sa), (mb, sb) = AttemptsOverSuccesses(a), AttemptsOverSuccesses(b)
    z = (mb - ma) / math.hypot(sa, sb)
    lines.append(f"  attempts over successes: {ma:.3f} ± {sa:.3f} -> {mb:.3f} ± {sb:.3f} (z {z:+.2f})")
    return lines


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--policy", default="pim")
    args = parser.parse_args(argv)
    try:
        a, b = Load(args.a, args.policy), Load(args.b, args.policy)
    except (OSError, KeyError, ValueError) as error:
        print(f"pim_bench_compare: cannot read the reports: {error}", file=sys.stderr)
        return 2
    if (a["num_tasks"], a["insertable_tasks"]) != (b["num_tasks"], b["insertable_tasks"]):
        print("pim_bench_compare: the two reports are not of the same tasks", file=sys.stderr)
        return 2
    print(f"{args.a} -> {args.b}")
    print("\n".join(Compare(a, b)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
