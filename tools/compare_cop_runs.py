"""Pairs the collisions of two tools/calibrate_contact_cop.py runs made with the same seed
(the same sockets and offsets) under two physics models, and prints how far the wrench
SIA reported moved: the normal force and the centre of pressure, by number of touching pins.

    python tools/compare_cop_runs.py A.json B.json [--json OUT.json]
"""

import argparse
import json

import numpy as np


def ComparePaired(a: dict, b: dict) -> dict:
    """{group: {n, normal_force_rel_max, normal_force_rel_median, cop_shift_median_mm,
    cop_shift_max_mm}} over collisions both runs reported, grouped by touching pins (1, 2+),
    plus how many each run reported."""
    pairs = []
    for x, y in zip(a["collisions"], b["collisions"]):
        if x["xy_m"] != y["xy_m"] or x["pin_offsets_m"] != y["pin_offsets_m"]:
            raise SystemExit("error: the runs did not try the same sockets and offsets (seed, episodes, attempts)")
        if "wrench" in x and "wrench" in y:
            pairs.append((x["touching"], x["normal_force_N"], y["normal_force_N"], np.subtract(y["cop_m"], x["cop_m"])))
    out: dict[str, object] = {
        "collisions": len(a["collisions"]),
        "reported_a": sum("wrench" in x for x in a["collisions"]),
        "reported_b": sum("wrench" in y for y in b["collisions"]),
    }
    for name, keep in (("touching_1", lambda t: t == 1), ("touching_2_or_more", lambda t: t >= 2), ("all", lambda t: True)):
        sel = [p for p in pairs if keep(p[0])]
        if not sel:
            out[name] = {"n": 0}
            continue
        rel = np.array([abs(fb - fa) / fa for _, fa, fb, _ in sel])
        shift = np.array([1e3 * np.linalg.norm(d) for *_, d in sel])
        out[name] = {
            "n": len(sel),
            "normal_force_rel_median": float(np.median(rel)),
            "normal_force_rel_max": float(np.max(rel)),
            "cop_shift_median_mm": float(np.median(shift)),
            "cop_shift_max_mm": float(np.max(shift)),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--json")
    args = parser.parse_args()
    with open(args.a) as f, open(args.b) as g:
        result = ComparePaired(json.load(f), json.load(g))
    result.update(a=args.a, b=args.b)
    print(json.dumps(result, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
