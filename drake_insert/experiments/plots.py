"""The paper's experiment figures (Sec. V) from simulated episodes, as PNGs (matplotlib).

Fig. 5: one PIM-guided insertion with a perception error of 0.35 mm and a bent pin: top
view, SIA mode and contact force over time. PIM benchmark: attempts and success of PIM and
its baselines (Sec. V-B). Fig. 4 is drawn from a learning run's epochs
(experiments/fig4.py, `drake-insert fig4`); `SiaGoals` here rebuilds SIA's goals for it.

`MakeReport(scenario, out_dir)` runs the Fig. 5 episode (and the benchmark, unless its
`pim-bench --json` results are given), writes the figures and returns the measured
numbers that docs/RESULTS.md sets beside the paper's.
"""

from pathlib import Path

import numpy as np

from drake_insert.cell.components import ComponentInstance, tolerance_m
from drake_insert.common.files import SaveFigureAtomically
from drake_insert.episode.run import EpisodeResult, RunEpisode
from drake_insert.episode.tasks import Task
from drake_insert.experiments.pim_bench import RunPimBench
from drake_insert.scenario import Scenario
from drake_insert.systems.pim.factory import POLICY_NAMES
from drake_insert.systems.sia import CellFrame, Mode, SiaLogic

# Fig. 5: a 0.35 mm perception error and pin 2 bent by 0.15 mm.
FIG5_PERCEPTION_ERROR_M = [0.0, -0.00035]
FIG5_BENT_PIN, FIG5_BEND_M = 2, [0.0, 0.00015]
PAPER = {
    "max_horizontal_error_m": 1e-4,
    "max_contact_force_N": 20.0,
    "pim_mean_attempts": 2.8,
    "random_mean_attempts": 3.7,
}


def Fig5Instance(scenario: Scenario) -> ComponentInstance:
    offsets = np.zeros((scenario.component.num_pins, 2))
    offsets[FIG5_BENT_PIN] = FIG5_BEND_M
    return ComponentInstance(pin_offsets_m=offsets, perception_error_m=np.array(FIG5_PERCEPTION_ERROR_M))


def SiaGoals(result: EpisodeResult, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """SIA's goal of each mode as a step function of time: times (k,) and p_WS goals (k, 3),
    rebuilt from the timeline and the attempted offsets with SIA's own pose functions. INSERT
    shows its final goal x̂* (its slow contact sub-goal lies on the same vertical line)."""
    cell = CellFrame(
        result.poses.X_WB_perceived, scenario.task.insertion_depth_m, tolerance_m(scenario.component, scenario.board)
    )
    logic = SiaLogic(scenario.sia, cell)
    attempts = iter(result.report["attempted_xy_m"])
    xy, goal = np.zeros(2), np.asarray(result.poses.p_WS_start_m, float)
    times, goals = [], []
    for t, mode in result.timeline:
        mode = Mode(mode)
        if mode == Mode.ALIGN:
            xy = np.asarray(next(attempts), float)
            goal = logic.alignment_pose(xy)
        elif mode == Mode.INSERT:
            goal = cell.insertion_pose(xy)
        elif mode == Mode.SAFE:
            goal = logic.alignment_pose(xy) + np.array([0.0, 0.0, scenario.sia.lift_height_m])
        times.append(t)
        goals.append(goal)
    times.append(result.times_s[-1])
    goals.append(goal)
    return np.array(times), np.array(goals)


def _EpisodeNumbers(result: EpisodeResult) -> dict:
    r = result.report
    keys = (
        "success",
        "attempts",
        "collisions",
        "max_contact_force_N",
        "longest_above_5N_s",
        "max_horizontal_tracking_error_m",
        "final_xy_error_m",
        "insertion_time_s",
        "sim_time_s",
    )
    return {k: r[k] for k in keys}


def PlotFig5(result: EpisodeResult, scenario: Scenario, path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    delta_m = tolerance_m(scenario.component, scenario.board)
    task = Task.FromInstance(result.instance)
    p_B = np.array([result.poses.X_WB_perceived.inverse().multiply(p) for p in result.p_WS_m])
    fig = plt.figure(figsize=(11, 6))
    grid = fig.add_gridspec(2, 2, width_ratios=[1.0, 1.3])
    top = fig.add_subplot(grid[:, 0])
    # Pin k inserts iff the offset x is within δ of e - d_k: the insertable poses are where
    # all these discs overlap.
    for k, centre in enumerate(task.board_error_m - task.pin_offsets_m):
        bent = np.linalg.norm(task.pin_offsets_m[k]) > 0
        top.add_patch(Circle(1e3 * centre, 1e3 * delta_m, fill=False, ls="--", color="tab:red" if bent else "tab:green"))
    top.plot(*(1e3 * p_B[:, :2].T), color="tab:blue", lw=1.0, label="socket S (top view)")
    tried = 1e3 * np.array(result.report["attempted_xy_m"]).reshape(-1, 2)
    top.scatter(tried[:, 0], tried[:, 1], color="black", zorder=3, s=20, label="attempted x̂*")
    for i, xy in enumerate(tried):
        top.annotate(str(i + 1), xy, textcoords="offset points", xytext=(4, 4), fontsize=8)
    top.plot([], [], ls="--", color="tab:green", label="pins within δ (straight)")
    top.plot([], [], ls="--", color="tab:red", label="pin within δ (bent)")
    top.scatter([0.0], [0.0], marker="+", color="grey", s=60, label="nominal x* (perceived)")
    top.set_aspect("equal")
    top.set_xlabel("x in board frame (mm)")
    top.set_ylabel("y in board frame (mm)")
    top.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    top.grid(alpha=0.3)

    mode_ax = fig.add_subplot(grid[0, 1])
    mode_ax.step(result.times_s, result.mode, where="post", color="tab:purple")
    mode_ax.set_yticks([m.value for m in Mode], [m.name for m in Mode], fontsize=8)
    mode_ax.set_ylabel("SIA state")
    mode_ax.grid(alpha=0.3)
    force_ax = fig.add_subplot(grid[1, 1], sharex=mode_ax)
    force_ax.plot(
        result.times_s, np.linalg.norm(result.contact_force_W, axis=1), color="tab:red", lw=1.0, label="|pin–board force|"
    )
    for level_N, text in ((scenario.sia.collision_threshold_N, "2 N alarm"), (5.0, "5 N"), (20.0, "20 N limit")):
        force_ax.axhline(level_N, color="grey", ls=":", lw=0.8)
        force_ax.annotate(text, (result.times_s[0], level_N), fontsize=7, va="bottom")
    force_ax.set_ylabel("contact force (N)")
    force_ax.set_xlabel("time (s)")
    force_ax.grid(alpha=0.3)
    r = result.report
    fig.suptitle(
        f"Fig. 5: PIM-guided insertion, perception error {1e3 * np.linalg.norm(FIG5_PERCEPTION_ERROR_M):.2f} mm and pin "
        f"{FIG5_BENT_PIN} bent {1e3 * np.linalg.norm(FIG5_BEND_M):.2f} mm: {r['attempts']} attempts, "
        f"{'success' if r['success'] else 'failure'}, peak {r['max_contact_force_N']:.1f} N"
    )
    fig.tight_layout()
    SaveFigureAtomically(fig, path, dpi=120, bbox_inches="tight")  # the legend is below the axes
    plt.close(fig)


def PlotPimBench(bench: dict, path: Path) -> None:
    """Mean attempts (over successes, and with each failure counted as max_trials + 1) and
    success rate per policy, the paper's numbers marked."""
    import matplotlib.pyplot as plt

    names = list(bench)
    labels = [f"{n}\n({bench[n]['num_tasks']} tasks)" for n in names]
    x = np.arange(len(names))
    fig, (attempts_ax, success_ax) = plt.subplots(1, 2, figsize=(10, 4))
    for offset, key, colour, text in (
        (-0.2, "mean_attempts_success", "tab:blue", "over successes"),
        (0.2, "mean_attempts_capped", "lightsteelblue", "failure counted as 21"),
    ):
        values = [bench[n][key] for n in names]
        attempts_ax.bar(x + offset, values, width=0.4, color=colour, label=text)
        for xi, value in zip(x + offset, values):
            attempts_ax.annotate(f"{value:.2f}", (xi, value), ha="center", va="bottom", fontsize=7)
    for i, name in enumerate(names):
        paper = PAPER.get(f"{name}_mean_attempts")
        if paper is not None:
            attempts_ax.scatter(
                [i - 0.2], [paper], marker="_", s=500, color="black", zorder=3, label="paper" if name == "pim" else None
            )
    attempts_ax.set_xticks(x, labels, fontsize=8)
    attempts_ax.set_ylabel("mean attempts")
    attempts_ax.set_ylim(0, 1.25 * max(bench[n]["mean_attempts_capped"] for n in names))
    attempts_ax.legend(fontsize=7, loc="upper center", ncol=3)
    success = [100 * bench[n]["success_rate"] for n in names]
    success_ax.bar(x, success, color="tab:green")
    for i, value in enumerate(success):
        success_ax.annotate(f"{value:.1f}", (i, value), ha="center", va="bottom", fontsize=8)
    success_ax.set_xticks(x, labels, fontsize=8)
    success_ax.set_ylabel("success on insertable tasks (%)")
    success_ax.set_ylim(0, 105)
    fig.suptitle("PIM standard benchmark (the same tasks for every policy), at most 20 trials")
    fig.tight_layout()
    SaveFigureAtomically(fig, path, dpi=120)
    plt.close(fig)


def RunReportBench(scenario: Scenario, num_tasks: int, greedy_tasks: int, seed: int) -> dict:
    """RunPimBench of every policy; the slow greedy reference (~1 s a proposal) on the
    first greedy_tasks of the same tasks only (RunPimBench's first tasks do not depend on
    their number)."""
    bench = RunPimBench(scenario, [p for p in POLICY_NAMES if p != "greedy"], num_tasks, seed, scenario.pim)
    return bench | RunPimBench(scenario, ["greedy"], min(num_tasks, greedy_tasks), seed, scenario.pim)


def MakeReport(
    scenario: Scenario,
    out_dir: str | Path,
    bench: dict | None = None,
    num_tasks: int = 200,
    greedy_tasks: int = 20,
    seed: int = 0,
) -> dict:
    """Runs the Fig. 5 episode and (unless `bench`, RunPimBench's result, is given) the
    PIM benchmark; writes fig5_pim_insertion.png and pim_benchmark.png into out_dir and
    returns the numbers beside the paper's."""
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig5 = RunEpisode(scenario, instance=Fig5Instance(scenario))
    PlotFig5(fig5, scenario, out / "fig5_pim_insertion.png")
    if bench is None:
        bench = RunReportBench(scenario, num_tasks, greedy_tasks, seed)
    PlotPimBench(bench, out / "pim_benchmark.png")
    return {
        "paper": PAPER,
        "fig5": _EpisodeNumbers(fig5) | {"attempted_xy_m": fig5.report["attempted_xy_m"]},
        "pim_benchmark": bench,
    }
