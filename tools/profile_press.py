"""Runs 1.5 s of a part's hydroelastic press (bench_sim.PressCase, after 0.1 s of contact)
for a native profiler, and prints its real-time factor. Where its time goes:

    perf record -g -o /tmp/press.perf python tools/profile_press.py --part dip20_socket
    perf report -i /tmp/press.perf --children --sort symbol -g none | grep % | sed 's/  */ /g' | cut -c1-200 \
        | head -80 > docs/figures/board_geometry_press_perf.txt
"""

import argparse
import time

from pydrake.systems.analysis import Simulator

from drake_insert.cell.parts import PartFootprint
from drake_insert.experiments.bench_sim import PressCase, _nominal_scenario
from drake_insert.scenario import DEFAULT_SCENARIO, LoadScenario
from drake_insert.stations.sim import MakeStation


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", default="dip20_socket")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    args = parser.parse_args()
    base = LoadScenario(DEFAULT_SCENARIO, [f"component.footprint={PartFootprint(args.part)}", *args.set])
    scenario = _nominal_scenario(base, "hydroelastic_with_fallback")
    diagram, _ = MakeStation(scenario)
    trajectory, _, contact_from_s = PressCase(scenario)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("joint_trajectory").FixValue(context, trajectory)
    diagram.GetInputPort("tare_request").FixValue(context, [0.0])
    simulator.Initialize()
    simulator.AdvanceTo(contact_from_s + 0.1)
    start = time.perf_counter()
    simulator.AdvanceTo(contact_from_s + 1.6)
    print(f"real-time factor {1.5 / (time.perf_counter() - start):.3f}")


if __name__ == "__main__":
    main()
