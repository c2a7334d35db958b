"""What the lateral forces of a calibration run's collisions say about where the pins hit:
per number of touching pins, the ratios F_x / F_z and F_y / F_z of the wrench SIA reported
(their mean and spread), and their correlation with the straight pins' tip offset from
their holes (x - e, the attempt's offset minus the board error), from a
`tools/calibrate_contact_cop.py` JSON. If the ratios do not vary with the offset, the
lateral forces carry nothing beyond the centre of pressure that PIM conditions on.

    python tools/contact_lateral_forces.py docs/figures/contact_cop_calibration_hydroelastic.json [--json OUT.json]
"""

import json
from pathlib import Path

import numpy as np

from drake_insert.common.arguments import OneLineArgumentParser


def LateralForceRows(collisions: list[dict]) -> dict[str, dict]:
    """Per touching-pin count (and "all"): collisions, mean and s.d. of F_x / F_z and
    F_y / F_z, and their correlations with the tip offset's x and y (mm)."""
    groups: dict[str, list[tuple[float, float, float, float]]] = {}
    for i, c in enumerate(collisions):
        if c.get("rejected") or not c.get("wrench"):
            continue
        f = np.asarray(c["wrench"][:3], float)  # the force, then the moment
        if not (np.all(np.isfinite(f)) and np.isfinite(c["normal_force_N"]) and c["normal_force_N"] > 0):
            raise ValueError(f"collision {i}: expected a finite wrench and normal_force_N > 0")
        offset_mm = 1e3 * (np.asarray(c["xy_m"], float) - np.asarray(c["board_error_m"], float))
        row = (f[0] / c["normal_force_N"], f[1] / c["normal_force_N"], *offset_mm)
        groups.setdefault(str(c["touching"]), []).append(row)
        groups.setdefault("all", []).append(row)
    out = {}
    for key, rows in sorted(groups.items(), key=lambda kv: (kv[0] != "all", kv[0].zfill(3))):
        a = np.array(rows)

        def corr(i: int, j: int, a: np.ndarray = a) -> float:
            """Pearson's r of columns i and j; nan with fewer than 3 rows or a constant column."""
            if len(a) < 3 or np.ptp(a[:, i]) == 0 or np.ptp(a[:, j]) == 0:
                return float("nan")
            return float(np.corrcoef(a[:, i], a[:, j])[0, 1])

        out[key] = {
            "collisions": len(a),
            "fx_over_fz_mean": float(a[:, 0].mean()),
            "fx_over_fz_std": float(a[:, 0].std()),
            "fy_over_fz_mean": float(a[:, 1].mean()),
            "fy_over_fz_std": float(a[:, 1].std()),
            "corr_fx_offset_x": corr(0, 2),
            "corr_fx_offset_y": corr(0, 3),
            "corr_fy_offset_x": corr(1, 2),
            "corr_fy_offset_y": corr(1, 3),
        }
    return out


def main() -> None:
    parser = OneLineArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("calibration", help="a tools/calibrate_contact_cop.py JSON")
    parser.add_argument("--json", help="write the rows as JSON")
    args = parser.parse_args()
    path = Path(args.calibration)
    try:
        collisions = json.loads(path.read_text())["collisions"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        parser.error(f"{path}: expected a calibrate_contact_cop.py JSON with 'collisions' ({type(err).__name__}: {err})")
    try:
        rows = LateralForceRows(collisions)
    except (ValueError, KeyError, TypeError, IndexError) as err:
        parser.error(f"{path}: {err}")
    if not rows:
        parser.error(f"{path}: no collision with a wrench")
    header = ("touching pins", "collisions", "F_x / F_z mean (s.d.)", "F_y / F_z mean (s.d.)")
    header += ("corr F_x, offset x / y", "corr F_y, offset x / y")
    print("| " + " | ".join(header) + " |")
    print("|---|---|---|---|---|---|")
    for key, r in rows.items():
        print(
            f"| {key} | {r['collisions']} | {r['fx_over_fz_mean']:.3f} ({r['fx_over_fz_std']:.3f}) "
            f"| {r['fy_over_fz_mean']:.3f} ({r['fy_over_fz_std']:.3f}) "
            f"| {r['corr_fx_offset_x']:.2f} / {r['corr_fx_offset_y']:.2f} "
            f"| {r['corr_fy_offset_x']:.2f} / {r['corr_fy_offset_y']:.2f} |"
        )
    if args.json:
        Path(args.json).write_text(json.dumps({"calibration": str(path), "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
