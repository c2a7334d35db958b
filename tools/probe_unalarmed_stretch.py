"""Replays one episode and logs, every 2 ms in [--t0, --t1], the ground-truth pin-board
force, the tared F/T reading SIA compares with its threshold, SIA's mode and goal, and the
number of pin-board contact surfaces: to tell an unalarmed stretch that SIA should have
caught from a transient the wrist sensor cannot carry (docs/TRANSFER.md). A diagnostic: it
reads SIA's and the contact monitor's internal state.

    PYTHONPATH=. python tools/probe_unalarmed_stretch.py --part dip40_socket --seed 3941510019 \
        --params docs/figures/transfer_family12x8_best_params.yaml --t0 17.34 --t1 17.38 [--json OUT.json]
"""

import argparse
import json
import sys

import numpy as np
from pydrake.systems.analysis import Simulator

from drake_insert.cell.parts import PartFootprint
from drake_insert.common.validation import ScenarioError
from drake_insert.episode.run import BuildInsertionDiagram
from drake_insert.parameters import ApplyParams, LoadParams
from drake_insert.scenario import DEFAULT_SCENARIO, LoadScenario
from drake_insert.systems.sia import Mode

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--part", required=True)
parser.add_argument("--seed", type=int, required=True)
parser.add_argument("--params", default=None)
parser.add_argument("--t0", type=float, required=True)
parser.add_argument("--t1", type=float, required=True)
parser.add_argument("--json", default=None)
args = parser.parse_args()
T0, T1 = args.t0, args.t1
try:  # bad input: one line, before any work
    scenario = LoadScenario(str(DEFAULT_SCENARIO), [f"component.footprint={PartFootprint(args.part)}"])
    if args.params:
        scenario = ApplyParams(scenario, LoadParams(args.params))
except ScenarioError as e:
    print(f"error: {e}", file=sys.stderr)
    sys.exit(2)
print(
    f"threshold {scenario.sia.collision_threshold_N} N, F/T {scenario.ft_sensor.rate_hz} Hz, step {scenario.plant.time_step} s",
)
built = BuildInsertionDiagram(scenario, args.seed)
sim = Simulator(built.diagram)
ctx = sim.get_mutable_context()
station = built.station
plant = station.GetSubsystemByName("plant")
monitor = station.GetSubsystemByName("contact_monitor")
sg = station.GetSubsystemByName("scene_graph")
sc_geoms, board_geoms = monitor._geometries
sia_ctx = built.sia.GetMyContextFromRoot(ctx)
st_ctx = station.GetMyContextFromRoot(ctx)
pl_ctx = plant.GetMyContextFromRoot(ctx)
sg_ctx = sg.GetMyContextFromRoot(ctx)
insp = sg.model_inspector()
sim.Initialize()
sim.AdvanceTo(T0)
rows = []
t = T0
while t < T1 - 1e-9:
    t = round(t + 0.002, 6)
    sim.AdvanceTo(t)
    mem = built.sia._memory and sia_ctx.get_abstract_state(0).get_value()
    f_true = station.GetOutputPort("contact_force_W").Eval(st_ctx)
    w = station.GetOutputPort("tared_wrench").Eval(st_ctx)
    sia_force = float(np.linalg.norm(w[:3] - mem.force_zero_N))
    p = station.GetOutputPort("tool_pose").Eval(st_ctx).translation()
    # contact breakdown
    cr = plant.get_contact_results_output_port().Eval(pl_ctx)
    parts = []
    for i in range(cr.num_hydroelastic_contacts()):
        info = cr.hydroelastic_contact_info(i)
        s = info.contact_surface()
        a, b = s.id_M(), s.id_N()
        F = info.F_Ac_W().translational()
        if a in sc_geoms and b in board_geoms:
            pass
        elif b in sc_geoms and a in board_geoms:
            F = -F
            a, b = b, a
        else:
            continue
        parts.append((insp.GetName(a), insp.GetName(b), [round(float(x), 3) for x in F], round(float(s.centroid()[2]), 5)))
    for i in range(cr.num_point_pair_contacts()):
        info = cr.point_pair_contact_info(i)
        parts.append(("pp", str(info.bodyA_index()), str(info.bodyB_index()), [round(x, 3) for x in info.contact_force()]))
    grasp = plant.GetPositions(pl_ctx)
    rows.append(
        dict(
            t=t,
            mode=Mode(mem.mode).name,
            phase=str(mem.goal.phase) if mem.goal else "",
            goal_z=float(mem.goal.p_WS_m[2]) if mem.goal else None,
            true_N=float(np.linalg.norm(f_true)),
            true_W=[round(float(x), 3) for x in f_true],
            sia_N=sia_force,
            tared=[round(float(x), 3) for x in w[:3]],
            zero=[round(float(x), 4) for x in mem.force_zero_N],
            thr=scenario.sia.collision_threshold_N,
            p_WS=[round(x, 6) for x in p],
            contacts=parts,
            alarms=list(mem.stats.collision_times_s),
        )
    )
for r in rows:
    print(
        f"{r['t']:.3f} {r['mode']:6s} {r['phase']:14s} true={r['true_N']:6.3f} {r['true_W']} sia={r['sia_N']:6.3f} "
        f"tared={r['tared']} z={r['p_WS'][2]:.6f} goal_z={r['goal_z']:.6f} ncontacts={len(r['contacts'])}"
    )
if args.json:
    with open(args.json, "w") as f:
        json.dump(rows, f, indent=1, default=str)
