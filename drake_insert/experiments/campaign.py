"""Randomized safety campaign (`drake-insert campaign`): full-physics episodes with
perception errors, bent pins, Table I parameters drawn from their safe ranges, dynamics
drawn from the scenario's `randomization` ranges (friction, socket mass, contact stiffness,
controller gains, board pose) and injected faults, on the process pool; reports the safety
figures of issues #9 and #20.

Every finished episode is appended to a JSON-lines file at once (`EpisodeLog`), so that
Ctrl-C or a killed run keeps what finished and `--resume` runs only the rest; the summary is
computed from the rows at the end (or at the interruption) and written whole."""

import dataclasses
import hashlib
import json
import os
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_insert.common.files import SaveFigureAtomically
from drake_insert.common.validation import ScenarioError
from drake_insert.parameters import PARAMETERS, RepairParams


@dataclass
class CampaignCase:
    """What one episode of the campaign injects (all drawn from its seed)."""

    seed: int
    perception_error_m: list
    params: dict
    overrides: list
    faults: list


def DrawCase(seed: int, max_perception_error_m: float = 0.0003) -> CampaignCase:
    """A random episode: perception error |e| ~ U(0, max) in a random direction (bent pins
    come from the scenario's defect model), every Table I parameter uniform in its range,
    and each fault with probability 1/4."""
    rng = np.random.default_rng(seed)
    radius, angle = rng.uniform(0.0, max_perception_error_m), rng.uniform(0.0, 2.0 * np.pi)
    error = [float(radius * np.cos(angle)), float(radius * np.sin(angle))]
    params = {}
    for name, spec in PARAMETERS.items():
        value = rng.integers(int(spec.low), int(spec.high) + 1) if spec.integer else rng.uniform(spec.low, spec.high)
        params[name] = int(value) if spec.integer else float(value)
    params = RepairParams(params)
    overrides, faults = [], []
    if rng.random() < 0.25:
        latency, jitter = rng.uniform(0.008, 0.06), rng.uniform(0.0, 0.04)
        overrides += [f"driver.latency_s={latency:.4f}", f"driver.latency_jitter_s={jitter:.4f}"]
        faults.append("latency")
    if rng.random() < 0.25:
        bias = rng.normal(0.0, 1.0, 3).round(3).tolist()
        overrides += [
            f"ft_sensor.bias_N={bias}",
            f"ft_sensor.noise_std_N={rng.uniform(0.0, 0.3):.3f}",
            f"ft_sensor.dropout_probability={rng.uniform(0.0, 0.3):.3f}",
        ]
        faults.append("ft_sensor")
    if rng.random() < 0.25:
        overrides.append(f"faults.planner_infeasible_goal_id={int(rng.integers(1, 8))}")
        faults.append("planner")
    if rng.random() < 0.25:
        overrides += [
            f"faults.policy_fault={rng.choice(['raise', 'timeout'])}",
            f"faults.policy_fault_after_failures={int(rng.integers(0, 3))}",
        ]
        faults.append("policy")
    return CampaignCase(seed, error, params, overrides, faults)


def DrawDynamics(seed: int, base) -> tuple[list[str], dict]:
    """The episode's dynamics, uniform in base.randomization's ranges (a stream of its own,
    so the faults drawn by DrawCase stay those of the same seed): (overrides, values)."""
    r = base.randomization
    rng = np.random.default_rng([seed, 1])
    draw = lambda bounds: float(rng.uniform(*bounds)) if bounds else None  # noqa: E731
    values = {
        "friction_coefficient": draw(r.friction_coefficient),
        "socket_mass_kg": draw(r.socket_mass_kg),
        "contact_stiffness_scale": draw(r.contact_stiffness_scale),
        "controller_gain_scale": draw(r.controller_gain_scale),
        "board_x_offset_m": draw(r.board_x_offset_m),
        "board_y_offset_m": draw(r.board_y_offset_m),
        "board_yaw_rad": draw(r.board_yaw_rad),
    }
    overrides = []
    if values["friction_coefficient"] is not None:
        overrides.append(f"contact.friction_coefficient={values['friction_coefficient']!r}")
    if values["socket_mass_kg"] is not None:
        overrides.append(f"component.body_mass_kg={values['socket_mass_kg']!r}")
    if (scale := values["contact_stiffness_scale"]) is not None:
        overrides += [
            f"contact.point_stiffness_N_m={base.contact.point_stiffness_N_m * scale!r}",
            f"contact.pin_hydroelastic_modulus_Pa={base.contact.pin_hydroelastic_modulus_Pa * scale!r}",
        ]
    if (scale := values["controller_gain_scale"]) is not None:
        overrides += [
            f"driver.kp_per_s2={base.driver.kp_per_s2 * scale!r}",
            f"driver.kd_per_s={base.driver.kd_per_s * float(np.sqrt(scale))!r}",
        ]
    if values["board_x_offset_m"] is not None or values["board_y_offset_m"] is not None:
        x, y, z = base.board.position_m
        position = [x + (values["board_x_offset_m"] or 0.0), y + (values["board_y_offset_m"] or 0.0), z]
        overrides.append(f"board.position_m=[{position[0]!r}, {position[1]!r}, {position[2]!r}]")
    if values["board_yaw_rad"] is not None:
        overrides.append(f"board.yaw_rad={base.board.yaw_rad + values['board_yaw_rad']!r}")
    return overrides, {k: v for k, v in values.items() if v is not None}


@dataclass
class RunCase:
    """Runs one campaign episode in a worker; returns a row (never raises: an exception is
    counted as uncaught and its text kept)."""

    scenario_file: str
    overrides: tuple = ()
    log_dir: str = ""  # non-empty: write each episode's MCAP log there, as seed_<seed>.mcap

    def __call__(self, seed: int) -> dict:
        case = DrawCase(seed)
        row = {"seed": seed, "faults": case.faults, "dynamics": {}, "uncaught_exception": ""}
        try:
            from drake_insert.cell.components import is_insertable, pin_tolerances_m
            from drake_insert.episode.run import RunEpisode
            from drake_insert.scenario import LoadScenario

            base = LoadScenario(self.scenario_file, list(self.overrides))
            dynamics, row["dynamics"] = DrawDynamics(seed, base)
            # The injected policy timeout sleeps 1.5 x policy.timeout_s: 0.5 s keeps it short.
            # Other episodes keep the scenario's deadline: it is wall-clock, and on a loaded
            # machine a PIM proposal can take over 0.5 s (a fault the load made, not the draw).
            deadline = ["policy.timeout_s=0.5"] if "policy" in case.faults else []
            scenario = LoadScenario(self.scenario_file, [*self.overrides, *deadline, *dynamics, *case.overrides])
            scenario = dataclasses.replace(
                scenario, instance=dataclasses.replace(scenario.instance, perception_error_m=case.perception_error_m)
            )
            log_path = Path(self.log_dir) / f"seed_{seed}.mcap" if self.log_dir else None
            result = RunEpisode(scenario, params=case.params, seed=seed, log_path=log_path)
            r = result.report
            delta = pin_tolerances_m(scenario.component, scenario.board)
            tips = np.asarray(result.instance.pin_offsets_m) + np.asarray(result.instance.perception_error_m)
            row.update(
                success=r["success"],
                reason=r["reason"],
                insertable=bool(is_insertable(tips, delta)),
                attempts=r["attempts"],
                collisions_detected=r["collisions"],
                collisions_occurred=r["collisions_occurred"],
                collisions_undetected=r["collisions_undetected"],
                collisions_unalarmed_within_tolerance=r["collisions_unalarmed_within_tolerance"],
                unalarmed_stretches=r["unalarmed_stretches"],
                max_contact_force_N=r["max_contact_force_N"],
                longest_above_5N_s=r["longest_above_5N_s"],
                sim_time_s=r["sim_time_s"],
                wall_time_s=r["wall_time_s"],
            )
        except Exception as e:  # counted, never hidden
            row["uncaught_exception"] = "".join(traceback.format_exception_only(type(e), e)).strip()
        return row


def Summarize(rows: list[dict]) -> dict:
    """The campaign's figures over its episode rows."""
    ran = [r for r in rows if not r["uncaught_exception"]]
    value = lambda key: np.array([r[key] for r in ran], dtype=float)  # noqa: E731
    return {
        "episodes": len(rows),
        "successes": int(sum(r["success"] for r in ran)),
        "uninsertable": int(sum(not r["insertable"] for r in ran)),
        "episodes_with_injected_faults": int(sum(bool(r["faults"]) for r in rows)),
        "ended_by_fault": int(sum(r["reason"].startswith(("fault", "infeasible")) for r in ran)),
        "peak_contact_force_N": float(value("max_contact_force_N").max()) if ran else 0.0,
        "episodes_peak_force_ge_20N": int(np.sum(value("max_contact_force_N") >= 20.0)) if ran else 0,
        "longest_above_5N_s": float(value("longest_above_5N_s").max()) if ran else 0.0,
        "collisions_detected": int(value("collisions_detected").sum()) if ran else 0,
        "collisions_occurred": int(value("collisions_occurred").sum()) if ran else 0,
        # A true collision (ground-truth force above the alarm threshold) with no SIA alarm in
        # it: the alarm count alone would hide one behind a false alarm of a biased sensor.
        "collisions_undetected": int(value("collisions_undetected").sum()) if ran else 0,
        "episodes_with_undetected_collisions": int(sum(r["collisions_undetected"] > 0 for r in ran)),
        # Missed alarms within metrics.DETECTION_TOLERANCE_N above the threshold (listed per
        # episode in unalarmed_stretches): what a sensor at the weld cannot resolve.
        "collisions_unalarmed_within_tolerance": int(sum(r.get("collisions_unalarmed_within_tolerance", 0) for r in ran)),
        "uncaught_exceptions": len(rows) - len(ran),
        "episodes_with_randomized_dynamics": int(sum(bool(r.get("dynamics")) for r in rows)),
        "sim_time_s_total": float(value("sim_time_s").sum()) if ran else 0.0,
    }


EPISODE_LOG_FORMAT = "drake-insert campaign episodes 1"


def CampaignSeeds(seed: int, episodes: int) -> list[int]:
    """Episode i's seed, from (seed, i): the first n episodes of a longer campaign with the
    same seed are those of a campaign of n."""
    return [int(np.random.SeedSequence([seed, i]).generate_state(1)[0]) for i in range(episodes)]


def CampaignHeader(scenario_file: str | Path, overrides, seed: int) -> dict:
    """What defines a campaign's episodes (the first line of its episode log): the scenario
    file (with a hash of its text), the overrides and the seed."""
    text = Path(scenario_file).read_bytes()
    return {
        "format": EPISODE_LOG_FORMAT,
        "scenario": str(scenario_file),
        "scenario_sha256": hashlib.sha256(text).hexdigest(),
        "overrides": list(overrides),
        "seed": int(seed),
    }


class EpisodeLog:
    """The campaign's episodes as JSON lines: a header line (CampaignHeader), then one line
    per finished episode ({"index": i, **row}), each flushed and fsynced when it is written."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def Read(self, header: dict, seeds: list[int]) -> dict[int, dict]:
        """The finished rows by index; a last line cut short (a run stopped while writing it) is
        said on stderr and dropped from the file. A ScenarioError (file, line, what) for a line
        that is not JSON, a header that differs from `header` (naming the field), a repeated
        index, or an index or seed that is not one of `seeds`."""
        rows: dict[int, dict] = {}
        try:
            with open(self.path, encoding="utf-8") as f:
                lines = f.readlines()
        except UnicodeDecodeError as e:
            raise ScenarioError(f"{self.path}: not UTF-8 text (byte {e.start}); expected a campaign's episode log") from None
        if lines and not lines[-1].endswith("\n"):
            # The line a stopped run was writing: that episode runs again (the file is cut
            # back to the last whole line before anything is appended).
            dropped = lines.pop()
            print(
                f"campaign: '{self.path}' line {len(lines) + 1} was cut short by a stopped run; "
                f"that episode runs again: {dropped[:60]!r}",
                file=sys.stderr,
            )
            with open(self.path, "r+b") as f:
                f.truncate(sum(len(line.encode("utf-8")) for line in lines))
        for number, line in enumerate(lines, 1):
            where = f"{self.path}:{number}"
            try:
                value = json.loads(line)
            except ValueError as e:
                raise ScenarioError(f"{where}: not a JSON line ({e}); the episode log is corrupted") from None
            if not isinstance(value, dict):
                raise ScenarioError(f"{where}: expected a JSON object")
            if number == 1:
                for key in header:
                    if value.get(key) != header[key]:
                        raise ScenarioError(
                            f"{where}: {key} is {value.get(key)!r} in the log, {header[key]!r} in this run; "
                            "--resume continues the same campaign only"
                        )
                continue
            index = value.get("index")
            if not isinstance(index, int) or not 0 <= index < len(seeds):
                raise ScenarioError(f"{where}: index {index!r}: expected an episode index in [0, {len(seeds)})")
            if index in rows:
                raise ScenarioError(f"{where}: episode {index} is logged twice")
            if value.get("seed") != seeds[index]:
                raise ScenarioError(f"{where}: seed {value.get('seed')!r}: episode {index}'s seed is {seeds[index]}")
            rows[index] = {k: v for k, v in value.items() if k != "index"}
        if not lines:
            raise ScenarioError(f"{self.path}:1: empty; expected the campaign's header line")
        return rows

    def Start(self, header: dict) -> None:
        """A new log holding only the header (replaces nothing: the CLI refused an existing one)."""
        self._append(header, mode="w")

    def Append(self, index: int, row: dict) -> None:
        self._append({"index": index, **row})

    def _append(self, value: dict, mode: str = "a") -> None:
        with open(self.path, mode, encoding="utf-8") as f:
            f.write(json.dumps(value, default=_JsonDefault) + "\n")
            f.flush()
            os.fsync(f.fileno())


def _JsonDefault(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during a campaign: the rows of the episodes that finished (also in the episode
    log, if there is one)."""

    def __init__(self, rows: list[dict], planned: int):
        super().__init__(f"{len(rows)} of {planned} episodes finished")
        self.rows, self.planned = rows, planned


def RunCampaign(
    scenario_file: str,
    overrides,
    episodes: int,
    seed: int,
    executor,
    log_dir: str | Path | None = None,
    episode_log: str | Path | None = None,
    resume: bool = False,
    run: Any = None,
) -> tuple[dict, list[dict]]:
    """Runs the episodes (seeds derived from `seed`) on the executor; returns (summary, rows in
    episode order). log_dir: write one MCAP log per episode there (made if missing).
    episode_log: append every finished episode there (EpisodeLog); resume: read it first and
    run only the episodes it lacks. Ctrl-C raises CampaignInterrupted with the finished rows.
    run: the per-episode function (default RunCase; a test's stand-in)."""
    seeds = CampaignSeeds(seed, episodes)
    log = EpisodeLog(episode_log) if episode_log is not None else None
    done: dict[int, dict] = {}
    if log is not None:
        header = CampaignHeader(scenario_file, overrides, seed)
        if resume:
            done = log.Read(header, seeds)
        else:
            log.Start(header)
    if log_dir is not None:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
    if run is None:
        run = RunCase(scenario_file, tuple(overrides), str(log_dir) if log_dir is not None else "")
    todo = [i for i in range(episodes) if i not in done]
    try:
        with executor:
            for position, row in executor.map(run, [(seeds[i],) for i in todo]):
                done[todo[position]] = row
                if log is not None:
                    log.Append(todo[position], row)
    except KeyboardInterrupt:
        raise CampaignInterrupted([done[i] for i in sorted(done)], episodes) from None
    rows = [done[i] for i in range(episodes)]
    return Summarize(rows), rows


def PlotCampaign(rows: list[dict], path) -> None:
    """Peak force and longest stretch above 5 N per episode, against the limits."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ran = [r for r in rows if not r["uncaught_exception"]]
    force = np.array([r["max_contact_force_N"] for r in ran])
    above = np.array([r["longest_above_5N_s"] for r in ran]) * 1e3
    faulty = np.array([bool(r["faults"]) for r in ran])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for mask, label, colour in ((~faulty, "no fault injected", "tab:blue"), (faulty, "faults injected", "tab:orange")):
        axes[0].hist(force[mask], bins=30, range=(0, 25), alpha=0.7, label=label, color=colour)
        axes[1].hist(above[mask], bins=30, range=(0, 60), alpha=0.7, label=label, color=colour)
    axes[0].axvline(20.0, color="red", ls="--", label="20 N limit")
    axes[1].axvline(50.0, color="red", ls="--", label="50 ms limit")
    axes[0].set_xlabel("peak pin-board force per episode (N)")
    axes[1].set_xlabel("longest stretch above 5 N per episode (ms)")
    for ax in axes:
        ax.set_ylabel("episodes")
        ax.legend(fontsize=8)
    fig.suptitle(f"Safety campaign: {len(rows)} randomized episodes")
    fig.tight_layout()
    SaveFigureAtomically(fig, path, dpi=110)
    plt.close(fig)
