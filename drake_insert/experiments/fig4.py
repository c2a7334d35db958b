"""Fig. 4 from SLM epochs (paper Sec. V-A): the socket's tracking for the best parameters of
several generations of a low-phase learning run, and two PIM-guided insertions, each
repeated with different policy seeds and sensor noise so that the repeats differ.

`Fig4Sets(generations_csv, epochs)` reads the generations' best low-phase parameters from a
`learn --group low` run (its generations.csv). `RunFig4(...)` runs every set and PIM run
`repeats` times (the episode seed draws the F/T noise, OCCT's recorded planning times and
PIM's proposals), in an executor; `PlotFig4` draws X, Y, Z of S against SIA's goals and the
horizontal deviation of the vertical moves against the paper's 1e-4 m bound.
"""

import csv
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_insert.common.files import SaveFigureAtomically
from drake_insert.common.validation import ScenarioError
from drake_insert.parameters import GroupNames, ValidateParams

# The paper's bound on the horizontal error of the vertical moves (Sec. V-A), m.
HORIZONTAL_ERROR_BOUND_M = 1e-4
# The two PIM-guided runs: perception error (perceived minus true, m) PIM must correct.
FIG4_PIM_ERRORS_M = {"PIM0": (0.0, -0.0003), "PIM1": (-0.00025, -0.0002)}


@dataclass(frozen=True)
class Fig4Run:
    """One curve family of Fig. 4: low-phase params, and a perception error (PIM runs)."""

    label: str
    params: dict
    perception_error_m: tuple[float, float] = (0.0, 0.0)


def Fig4Sets(generations_csv: str | Path, epochs: Sequence[int]) -> list[Fig4Run]:
    """The best low-phase params of each epoch (generation) of a learning run."""
    path = Path(generations_csv)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = {int(r["generation"]): r for r in csv.DictReader(f)}
    except (OSError, KeyError, ValueError) as e:
        raise ScenarioError(f"fig4: cannot read the generations file '{path}': {e}") from None
    names = GroupNames("low")
    runs = []
    for epoch in epochs:
        if epoch not in rows:
            raise ScenarioError(f"fig4: generation {epoch} is not in '{path}' (it has {min(rows)}..{max(rows)})")
        try:
            params = ValidateParams({n: float(rows[epoch][n]) for n in names})
        except (KeyError, ValueError):
            raise ScenarioError(f"fig4: '{path}' is not a low-phase generations.csv (columns {', '.join(names)})") from None
        reward = float(rows[epoch]["best_reward"])
        runs.append(Fig4Run(f"gen {epoch} (learn {reward:.2f})", params))
    return runs


def Fig4PimRuns(params: Mapping) -> list[Fig4Run]:
    """The two PIM-guided runs, with `params` (the last epoch's) and the scenario's PIM."""
    return [Fig4Run(label, dict(params), error) for label, error in FIG4_PIM_ERRORS_M.items()]


def Fig4Episode(scenario_file: str, overrides: tuple, run: Fig4Run, seed: int) -> dict:
    """One episode of Fig. 4 (in a worker): the trajectories to plot and the numbers."""
    from drake_insert.cell.components import ComponentInstance
    from drake_insert.episode.run import HorizontalDeviation_m, RunEpisode
    from drake_insert.experiments.plots import SiaGoals
    from drake_insert.parameters import ApplyParams
    from drake_insert.scenario import LoadScenario

    scenario = ApplyParams(LoadScenario(scenario_file, [*overrides, f"random_seed={seed}"]), run.params)
    instance = ComponentInstance(
        pin_offsets_m=np.zeros((scenario.component.num_pins, 2)), perception_error_m=np.asarray(run.perception_error_m, float)
    )
    result = RunEpisode(scenario, seed=seed, instance=instance)
    p0 = result.poses.p_WS_insert_m  # the nominal insertion pose x* at the perceived board
    goal_t, goal_p = SiaGoals(result, scenario)
    r = result.report
    keys = (
        "success",
        "attempts",
        "collisions",
        "max_contact_force_N",
        "max_sensor_force_N",
        "max_horizontal_tracking_error_m",
        "insertion_time_s",
        "reward",
        "sim_time_s",
        "wall_time_s",
    )
    return {
        "numbers": {k: r[k] for k in keys} | {"seed": seed, "attempted_xy_m": r["attempted_xy_m"]},
        "times_s": result.times_s,
        "p_mm": 1e3 * (result.p_WS_m - p0),
        "goal_times_s": goal_t,
        "goal_mm": 1e3 * (goal_p - p0),
        "horizontal_deviation_m": HorizontalDeviation_m(result.p_WS_m, result.mode),
    }


def RunFig4(
    scenario_file: str, overrides: Sequence[str], runs: Sequence[Fig4Run], repeats: int, seed: int, executor
) -> dict[str, list[dict]]:
    """Every run `repeats` times; repeat k of run i has episode seed seed + 100 i + k."""
    jobs = [(run, seed + 100 * i + k) for i, run in enumerate(runs) for k in range(repeats)]
    results: dict[int, dict] = {}
    for index, episode in executor.map(Fig4Episode, [(scenario_file, tuple(overrides), run, s) for run, s in jobs]):
        results[index] = episode
    out: dict[str, list[dict]] = {run.label: [] for run in runs}
    for index, (run, _) in enumerate(jobs):
        out[run.label].append(results[index])
    return out


def Fig4Summary(runs: Sequence[Fig4Run], episodes: Mapping[str, list[dict]]) -> dict:
    """The JSON beside the figure: each run's params and each repeat's numbers, and the
    worst over the repeats."""
    summary = {}
    for run in runs:
        numbers = [e["numbers"] for e in episodes[run.label]]
        summary[run.label] = {
            "params": run.params,
            "perception_error_m": list(run.perception_error_m),
            "repeats": numbers,
            "all_succeeded": all(n["success"] for n in numbers),
            "max_horizontal_tracking_error_m": max(n["max_horizontal_tracking_error_m"] for n in numbers),
            "max_sensor_force_N": max(n["max_sensor_force_N"] for n in numbers),
            "max_contact_force_N": max(n["max_contact_force_N"] for n in numbers),
            "insertion_time_s": [n["insertion_time_s"] for n in numbers],
            "attempts": [n["attempts"] for n in numbers],
        }
    return summary


def PlotFig4(episodes: Mapping[str, list[dict]], path: str | Path, title: str) -> None:
    """X, Y, Z of S (solid, one line per repeat) and SIA's goals (dotted), relative to x*,
    and the horizontal deviation during INSERT with the paper's 1e-4 m bound."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, gridspec_kw={"height_ratios": [1, 1, 1, 1.2]})
    colours = plt.cm.tab10(np.arange(len(episodes)))
    for (label, repeats), colour in zip(episodes.items(), colours):
        for k, e in enumerate(repeats):
            for axis in range(3):
                axes[axis].plot(
                    e["times_s"], e["p_mm"][:, axis], color=colour, lw=1.0, alpha=0.8, label=label if k == 0 else None
                )
                if k == 0:
                    axes[axis].step(e["goal_times_s"], e["goal_mm"][:, axis], where="post", color=colour, lw=0.8, ls=":")
            deviation = np.maximum(e["horizontal_deviation_m"], 1e-10)  # log axis: a line exactly on the goal at 1e-10
            axes[3].plot(e["times_s"], deviation, color=colour, lw=0.9, alpha=0.8)
    axes[0].plot([], [], color="black", lw=0.8, ls=":", label="SIA goal")
    for ax, name in zip(axes, "XYZ"):
        ax.set_ylabel(f"{name} − x* (mm)")
        ax.grid(alpha=0.3)
    axes[3].axhline(HORIZONTAL_ERROR_BOUND_M, color="tab:red", ls="--", lw=1.2, label="paper bound 1e-4 m")
    axes[3].set_yscale("log")
    axes[3].set_ylim(1e-10, 1e-3)
    axes[3].set_ylabel("horizontal deviation\nin INSERT (m)")
    axes[3].legend(fontsize=8, loc="upper right")
    axes[3].grid(alpha=0.3, which="both")
    axes[-1].set_xlabel("time (s)")
    fig.legend(*axes[0].get_legend_handles_labels(), ncol=4, fontsize=8, loc="lower center")
    fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=10)
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))
    SaveFigureAtomically(fig, path, dpi=110)
    plt.close(fig)
