"""Median wall time of building the full insertion diagram (station with the part's
contact geometry and board, SIA, OCCT, PIM) for the paper socket and every library part:
how cheap it is to swap parts in a learning loop.

    python tools/bench_part_builds.py [--scenario FILE] [--repeats N] [--parts A,B] [--json OUT.json]

The first build of a part in a process also draws contact PIM's class prior (memoized,
systems/pim/contact.py); it is reported apart (first_s), the median is over the rest.
"""

import argparse
import json
import statistics
import time

from drake_insert.cell.models import board_boxes, board_surface_mesh
from drake_insert.cell.parts import PartFootprint, PartNames
from drake_insert.episode.run import BuildInsertionDiagram
from drake_insert.scenario import DEFAULT_SCENARIO, LoadScenario


def BenchBuilds(scenario_file: str, repeats: int, parts: list[str] | None = None, overrides=()) -> dict:
    """{part: {median_s, min_s, first_s, num_pins, board_geometries, repeats}}, "paper_socket"
    for the scenario's own."""
    out = {}
    for name in parts or ["paper_socket", *PartNames()]:
        part = [] if name == "paper_socket" else [f"component.footprint={PartFootprint(name)}"]
        times = []
        for _ in range(repeats + 1):
            start = time.perf_counter()
            scenario = LoadScenario(scenario_file, [*overrides, *part])  # the footprint is read every time
            BuildInsertionDiagram(scenario, seed=0)
            times.append(time.perf_counter() - start)
        first, times = times[0], times[1:]
        out[name] = {
            "median_s": statistics.median(times),
            "min_s": min(times),
            "first_s": first,
            "num_pins": scenario.component.num_pins,
            "board_geometries": _BoardGeometries(scenario),
            "repeats": repeats,
        }
        n = scenario.component.num_pins
        median = statistics.median(times)
        print(f"{name:<16} pins {n:>3}  median {median:.3f} s  min {min(times):.3f} s  first {first:.3f} s", flush=True)
    return out


def _BoardGeometries(scenario) -> int:
    """How many proximity geometries the station registers for the board (AddBoard)."""
    hydroelastic = scenario.plant.contact_model != "point"
    mesh = hydroelastic and scenario.board.hydroelastic_geometry == "mesh"
    if mesh and board_surface_mesh(scenario.component, scenario.board) is not None:
        return 1
    return len(board_boxes(scenario.component, scenario.board))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(DEFAULT_SCENARIO))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--parts", help="comma-separated part names (default: paper_socket and every part)")
    parser.add_argument("--set", action="append", default=[], help="a scenario override for every build")
    parser.add_argument("--json")
    args = parser.parse_args()
    results = BenchBuilds(args.scenario, args.repeats, args.parts.split(",") if args.parts else None, args.set)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"scenario": args.scenario, "set": args.set, "parts": results}, f, indent=2)
            f.write("\n")


if __name__ == "__main__":
    main()
