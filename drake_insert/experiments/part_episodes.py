"""Full-physics episodes of one part with fixed parameters (`drake-insert episodes`): the
transfer experiment's physics measure (docs/TRANSFER.md).

Unlike the safety campaign (random parameters and faults), every episode runs the same
Table I parameters on an instance of the part drawn from the scenario's defect and
perception models. With insertable_only the seeds whose instance no pose inserts are
skipped (counted), so that "success on insertable instances" has a fixed denominator.
"""

import traceback
from dataclasses import dataclass

import numpy as np


def EpisodeSeeds(seed: int, count: int) -> list[int]:
    """The `count` episode seeds derived from `seed` (the campaign's derivation)."""
    return [int(np.random.SeedSequence([seed, i]).generate_state(1)[0]) for i in range(count)]


def InsertableSeeds(scenario, seed: int, count: int, max_draws: int = 10_000) -> tuple[list[int], int]:
    """The first `count` episode seeds from `seed` whose instance (its bent pins and
    perception error) some pose inserts, and how many were skipped before them."""
    from drake_insert.cell.components import is_insertable, pin_tolerances_m
    from drake_insert.scenario import SampleComponentInstance

    delta = pin_tolerances_m(scenario.component, scenario.board)
    chosen, skipped = [], 0
    for s in EpisodeSeeds(seed, max_draws):
        instance = SampleComponentInstance(scenario, s)
        tips = np.asarray(instance.pin_offsets_m) + np.asarray(instance.perception_error_m)
        if is_insertable(tips, delta):
            chosen.append(s)
            if len(chosen) == count:
                return chosen, skipped
        else:
            skipped += 1
    raise ValueError(f"defects/perception: fewer than {count} insertable instances in {max_draws} draws")


@dataclass
class RunPartEpisode:
    """One episode in a worker (picklable: the scenario file, overrides and parameters);
    returns a row and never raises (an exception is kept as text and counted)."""

    scenario_file: str
    overrides: tuple = ()
    params: tuple = ()  # (name, value) pairs

    def __call__(self, seed: int) -> dict:
        row: dict = {"seed": seed, "uncaught_exception": ""}
        try:
            from drake_insert.cell.components import is_insertable, pin_tolerances_m
            from drake_insert.episode.run import RunEpisode
            from drake_insert.scenario import LoadScenario

            scenario = LoadScenario(self.scenario_file, list(self.overrides))
            result = RunEpisode(scenario, params=dict(self.params), seed=seed)
            r = result.report
            delta = pin_tolerances_m(scenario.component, scenario.board)
            tips = np.asarray(result.instance.pin_offsets_m) + np.asarray(result.instance.perception_error_m)
            row.update(
                success=bool(r["success"]),
                reason=r["reason"],
                insertable=bool(is_insertable(tips, delta)),
                bent_pins=int(np.sum(np.linalg.norm(result.instance.pin_offsets_m, axis=1) > 0.0)),
                attempts=int(r["attempts"]),
                collisions_detected=int(r["collisions"]),
                collisions_occurred=int(r["collisions_occurred"]),
                collisions_undetected=int(r["collisions_undetected"]),
                collisions_unalarmed_within_tolerance=int(r.get("collisions_unalarmed_within_tolerance", 0)),
                max_contact_force_N=float(r["max_contact_force_N"]),
                time_above_5N_s=float(r["time_above_5N_s"]),
                longest_above_5N_s=float(r["longest_above_5N_s"]),
                sim_time_s=float(r["sim_time_s"]),
                wall_time_s=float(r["wall_time_s"]),
            )
        except Exception as e:  # counted, never hidden
            row["uncaught_exception"] = "".join(traceback.format_exception_only(type(e), e)).strip()
        return row


def SummarizeEpisodes(rows: list[dict]) -> dict:
    """The physics measures of the transfer table over a part's episode rows."""
    ran = [r for r in rows if not r["uncaught_exception"]]
    insertable = [r for r in ran if r["insertable"]]
    values = lambda key, rs=ran: np.array([r[key] for r in rs], dtype=float)  # noqa: E731
    successes = [r for r in ran if r["success"]]
    return {
        "episodes": len(rows),
        "insertable": len(insertable),
        "successes": len(successes),
        "successes_insertable": int(sum(r["success"] for r in insertable)),
        "mean_attempts_success": float(values("attempts", successes).mean()) if successes else float("nan"),
        "peak_contact_force_N": float(values("max_contact_force_N").max()) if ran else 0.0,
        "time_above_5N_s_max": float(values("time_above_5N_s").max()) if ran else 0.0,
        "longest_above_5N_s": float(values("longest_above_5N_s").max()) if ran else 0.0,
        "collisions_detected": int(values("collisions_detected").sum()) if ran else 0,
        "collisions_occurred": int(values("collisions_occurred").sum()) if ran else 0,
        "collisions_undetected": int(values("collisions_undetected").sum()) if ran else 0,
        "collisions_unalarmed_within_tolerance": int(sum(r.get("collisions_unalarmed_within_tolerance", 0) for r in ran)),
        "uncaught_exceptions": len(rows) - len(ran),
        "sim_time_s_total": float(values("sim_time_s").sum()) if ran else 0.0,
        "wall_time_s_total": float(values("wall_time_s").sum()) if ran else 0.0,
    }


def RunPartEpisodes(
    scenario_file: str, overrides, params: dict, episodes: int, seed: int, executor, insertable_only: bool = False
) -> tuple[dict, list[dict]]:
    """`episodes` episodes of the scenario (with its part overrides) and fixed params on
    the executor; returns (summary, rows). insertable_only: only instances that insert."""
    from drake_insert.scenario import LoadScenario

    skipped = 0
    if insertable_only:
        seeds, skipped = InsertableSeeds(LoadScenario(scenario_file, list(overrides)), seed, episodes)
    else:
        seeds = EpisodeSeeds(seed, episodes)
    run = RunPartEpisode(scenario_file, tuple(overrides), tuple(sorted(params.items())))
    rows: list = [None] * len(seeds)
    with executor:
        for index, row in executor.map(run, [(s,) for s in seeds]):
            rows[index] = row
    return {"uninsertable_seeds_skipped": skipped, **SummarizeEpisodes(rows)}, rows
