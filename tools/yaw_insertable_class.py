"""How often contact PIM's insertable class (contact.InsertableMask: the discs about the pin
offsets d_k intersect, i.e. a pose fits at theta = phi) calls a task non-insertable that
the task simulator inserts at some other turn (Task.insertable(turn=True)), on a scenario
with a board yaw error. Also the class prior pi_N both ways (the share of the prior the
class calls non-insertable, and the share no (x, y, theta) fits).

    PYTHONPATH=. python tools/yaw_insertable_class.py --part dip40_socket --tasks 2000 \
        --set defects.p_bend=0.027 --set perception.sigma_yaw_rad=0.0084 [--json OUT.json]
"""

import argparse
import json
import time

import numpy as np

from drake_insert.cell.components import pin_tolerances_m
from drake_insert.cell.parts import PartFootprint
from drake_insert.episode.tasks import SampleTasks
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.contact import InsertableMask, InsertableMaskWithYaw


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", default="dip40_socket")
    parser.add_argument("--tasks", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--json")
    args = parser.parse_args()
    scenario = LoadScenario(overrides=[f"component.footprint={PartFootprint(args.part)}", *args.set])
    delta = pin_tolerances_m(scenario.component, scenario.board)
    tasks = SampleTasks(scenario, args.tasks, args.seed)
    start = time.perf_counter()
    by_turn = np.array([task.insertable(delta, turn=True) for task in tasks])
    turn_s = time.perf_counter() - start
    by_translation = np.array([task.insertable(delta) for task in tasks])
    d = np.array([task.pin_offsets_m for task in tasks])
    mask_delta = delta if np.any(delta != delta[0]) else float(delta[0])
    start = time.perf_counter()
    mask = InsertableMask(d, mask_delta)
    mask_s = time.perf_counter() - start
    start = time.perf_counter()
    mask_yaw = InsertableMaskWithYaw(d, mask_delta, scenario.component.nominal_pin_xy_m())
    mask_yaw_s = time.perf_counter() - start
    turn_only = by_turn & ~mask
    out = {
        "part": args.part,
        "overrides": args.set,
        "tasks": args.tasks,
        "seed": args.seed,
        "insertable_by_turn": int(by_turn.sum()),
        "insertable_by_translation": int(by_translation.sum()),
        "class_insertable": int(mask.sum()),
        "class_insertable_but_not_by_turn": int((mask & ~by_turn).sum()),
        "turn_insertable_called_non_insertable": int(turn_only.sum()),
        "share_of_turn_insertable": float(turn_only.sum() / max(1, by_turn.sum())),
        "pi_N_class": float(np.mean(~mask)),
        "pi_N_turn": float(np.mean(~by_turn)),
        "yaw_class_insertable": int(mask_yaw.sum()),
        "yaw_class_disagreements_with_turn": int((mask_yaw != by_turn).sum()),
        "time_turn_test_per_task_s": turn_s / args.tasks,
        "time_class_per_task_s": mask_s / args.tasks,
        "time_yaw_class_per_task_s": mask_yaw_s / args.tasks,
    }
    for key, value in out.items():
        print(f"{key}: {value}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
