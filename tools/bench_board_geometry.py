"""The board's hydroelastic geometry side by side: the tangent boxes (board.hydroelastic_geometry:
boxes, the old board) against the one surface mesh (mesh, the default), per part, in one run:
the median build time of the full insertion diagram and the median real-time factor of the
hydroelastic press of every pin on the board surface (bench_sim.PressCase), with the load
average beside each figure (the machine is shared).

    python tools/bench_board_geometry.py [--parts paper_socket,dip20_socket,dip40_socket]
        [--build-repeats 5] [--press-repeats 3] [--json OUT.json]
"""

import argparse
import json
import os
import statistics
import time

from drake_insert.cell.parts import PartFootprint
from drake_insert.episode.run import BuildInsertionDiagram
from drake_insert.experiments.bench_sim import MeasureRtf, PressCase, _nominal_scenario
from drake_insert.scenario import DEFAULT_SCENARIO, LoadScenario

GEOMETRIES = ("boxes", "mesh")


def _Overrides(part: str, geometry: str) -> list[str]:
    footprint = [] if part == "paper_socket" else [f"component.footprint={PartFootprint(part)}"]
    return [*footprint, f"board.hydroelastic_geometry={geometry}"]


def BuildMedian_s(part: str, geometry: str, repeats: int) -> dict:
    """Median wall time of loading the scenario and building the insertion diagram, after
    one warm-up build (contact PIM's class prior is drawn once per part and process)."""
    times = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        BuildInsertionDiagram(LoadScenario(DEFAULT_SCENARIO, _Overrides(part, geometry)), seed=0)
        times.append(time.perf_counter() - start)
    return {"median_s": statistics.median(times[1:]), "min_s": min(times[1:]), "first_s": times[0]}


def PressRtf(part: str, geometry: str, repeats: int) -> dict:
    """The hydroelastic press's median real-time factor (wall and CPU) and its force."""
    scenario = _nominal_scenario(LoadScenario(DEFAULT_SCENARIO, _Overrides(part, geometry)), "hydroelastic_with_fallback")
    return MeasureRtf(scenario, PressCase, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default="paper_socket,dip20_socket,dip40_socket")
    parser.add_argument("--build-repeats", type=int, default=5)
    parser.add_argument("--press-repeats", type=int, default=3)
    parser.add_argument("--skip-press", action="store_true", help="build times only")
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = []
    for part in args.parts.split(","):
        for geometry in GEOMETRIES:
            row: dict[str, object] = {"part": part, "geometry": geometry, "load_before": os.getloadavg()[0]}
            row.update({f"build_{k}": v for k, v in BuildMedian_s(part, geometry, args.build_repeats).items()})
            if not args.skip_press:
                press = PressRtf(part, geometry, args.press_repeats)
                row.update(
                    press_rtf=press["rtf_median"],
                    press_rtf_cpu=press["rtf_cpu_median"],
                    press_force_N=press["final_contact_force_N"],
                )
            row["load_after"] = os.getloadavg()[0]
            rows.append(row)
            press_text = (
                ""
                if args.skip_press
                else f"  press {row['press_rtf']:.3f}x (CPU {row['press_rtf_cpu']:.3f}x, {row['press_force_N']:.3f} N)"
            )
            print(
                f"{part:<14} {geometry:<6} build median {row['build_median_s']:.3f} s (min {row['build_min_s']:.3f}){press_text}"
                f"  load {row['load_before']:.2f}->{row['load_after']:.2f}",
                flush=True,
            )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"build_repeats": args.build_repeats, "press_repeats": args.press_repeats, "rows": rows}, f, indent=2)
            f.write("\n")


if __name__ == "__main__":
    main()
