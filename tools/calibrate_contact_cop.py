"""Calibrates PIM's contact observation model against the physics cell: collides sockets
drawn from the scenario's models at offsets that cannot insert, and compares the centre
of pressure of the wrench SIA reports with each failure (cell/contact_observation.py) with
the model's prediction (equal forces on the tips that land on the board).

    .venv/bin/python tools/calibrate_contact_cop.py [--scenario scenarios/paper_cell_point.yaml]
        [--episodes 25] [--attempts 5] [--seed 0] [--set FIELD=VALUE] [--json docs/figures/contact_cop_calibration.json]

Prints the CoP error's distribution (per axis and radial, mm) overall and by the number of
touching pins, the averaged window's length and normal force, and writes every collision.
"""

import argparse
import json
import sys

import numpy as np

from drake_insert.cell.components import sample_instance, tolerance_m
from drake_insert.cell.contact_observation import (
    AcceptObservation,
    CentreOfPressure,
    ContactModelConfig,
    PredictedCop,
    TouchingPins,
    lever_arm_m,
)
from drake_insert.common.files import WriteAtomically
from drake_insert.episode.run import RunEpisode
from drake_insert.scenario import FAST_SCENARIO, LoadScenario
from drake_insert.systems.pim.api import Proposal


class _Log(list):
    """Shared by every copy the diagram makes of the policy (its state is deep-copied)."""

    def __deepcopy__(self, memo):
        return self


class RecordingScript:
    """Proposes the given offsets in turn and records the wrench of each failure."""

    def __init__(self, offsets_m: list, log: _Log):
        self.offsets_m, self.log, self._index = offsets_m, log, 0

    def reset(self, seed: int) -> None:
        self._index = 0

    def propose(self) -> Proposal:
        return Proposal(np.asarray(self.offsets_m[min(self._index, len(self.offsets_m) - 1)], float), float("nan"), False)

    def report_failure(self, xy_m, wrench=None) -> None:
        self.log.append((np.asarray(xy_m, float).tolist(), wrench))
        self._index += 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(FAST_SCENARIO))
    parser.add_argument("--episodes", type=int, default=25)
    parser.add_argument("--attempts", type=int, default=5, help="colliding offsets per episode")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--offset-std-mm", type=float, default=0.3, help="std of the tried offsets about x*")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="a scenario override")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    if args.episodes < 1 or args.attempts < 1:
        print("error: --episodes and --attempts: expected integers >= 1", file=sys.stderr)
        sys.exit(2)
    scenario = LoadScenario(args.scenario, [f"sia.max_failures={args.attempts}", *args.set])
    c = scenario.component
    delta = tolerance_m(c, scenario.board)
    L = lever_arm_m(c.pin_length_m, c.body_size_m[2])
    model = ContactModelConfig()
    P = c.nominal_pin_xy_m()
    rng = np.random.default_rng(args.seed)
    rows = []
    for episode in range(args.episodes):
        instance = sample_instance(c, scenario.defects, scenario.perception, scenario.instance, rng)
        d, e = np.asarray(instance.pin_offsets_m), -np.asarray(instance.perception_error_m)
        offsets = []
        while len(offsets) < args.attempts:  # offsets that cannot insert: every one collides
            xy = rng.normal(0.0, args.offset_std_mm * 1e-3, 2)
            if TouchingPins(d - e, xy, delta).any():
                offsets.append(xy)
        log = _Log()
        result = RunEpisode(scenario, seed=args.seed + episode, policy=RecordingScript(offsets, log), instance=instance)
        for xy, wrench in log:
            touching = TouchingPins(d - e, np.asarray(xy), delta)
            predicted, spread = PredictedCop(P + d, touching, model)
            row = dict(
                episode=episode,
                xy_m=xy,
                pin_offsets_m=d.tolist(),
                board_error_m=e.tolist(),
                touching=int(touching.sum()),
                predicted_m=predicted.tolist(),
                spread_m=float(spread),
            )
            if wrench is not None:
                cop, fz = CentreOfPressure(wrench.wrench_G, L)
                _obs, why = AcceptObservation(model, wrench.wrench_G, wrench.readings(model), L, P, scenario.defects.rho_max_m)
                row.update(
                    wrench=np.asarray(wrench.wrench_G).tolist(),
                    samples=wrench.samples,
                    duration_s=wrench.duration_s,
                    normal_force_N=fz,
                    cop_m=cop.tolist(),
                    error_m=(cop - predicted).tolist(),
                    rejected=why,
                )
            rows.append(row)
        print(f"episode {episode}: {len(log)} collisions, outcome {result.report.get('outcome')}", file=sys.stderr)
    summary = Summarize(rows)
    print(json.dumps(summary, indent=1))
    if args.json:
        out = {"scenario": args.scenario, "set": args.set, "seed": args.seed, "summary": summary, "collisions": rows}
        WriteAtomically(args.json, (json.dumps(out, indent=1) + "\n").encode())


def Summarize(rows: list) -> dict:
    """CoP error statistics in mm: overall and by number of touching pins."""

    def stats(sel):
        err = np.array([r["error_m"] for r in sel]) * 1e3
        if len(err) == 0:
            return {"n": 0}
        radial = np.linalg.norm(err, axis=1)
        return {
            "n": len(err),
            "std_x_mm": float(np.std(err[:, 0])),
            "std_y_mm": float(np.std(err[:, 1])),
            "mean_x_mm": float(np.mean(err[:, 0])),
            "mean_y_mm": float(np.mean(err[:, 1])),
            "radial_median_mm": float(np.median(radial)),
            "radial_p90_mm": float(np.percentile(radial, 90)),
            "radial_max_mm": float(np.max(radial)),
        }

    measured = [r for r in rows if "error_m" in r]
    accepted = [r for r in measured if not r["rejected"]]
    out = {
        "collisions": len(rows),
        "with_wrench": len(measured),
        "rejected": len(measured) - len(accepted),
        "samples_median": float(np.median([r["samples"] for r in measured])) if measured else float("nan"),
        "normal_force_median_N": float(np.median([r["normal_force_N"] for r in measured])) if measured else float("nan"),
        "all": stats(accepted),
    }
    for k in sorted({r["touching"] for r in accepted}):
        out[f"touching_{k}"] = stats([r for r in accepted if r["touching"] == k])
    return out


if __name__ == "__main__":
    main()
