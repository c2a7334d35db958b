"""The Safe Learning Module's learner (paper Section IV-D): CMA-ES over a group of Table I
parameters, maximizing an objective's reward, with logs that lose nothing and resume.

CMA-ES (the `cma` package, ask/tell) works in normalized coordinates u ∈ [0, 1]^n: each
parameter's search box [lo, hi] maps to [0, 1]. The box is the safe range, or in fine-tune
mode `range_fraction` of the range centred on the initial value, clipped to the safe range
(the paper fine-tuned within about 20 %). cma's `bounds` keep candidates inside [0, 1];
decoding clips again, rounds integers, and repairs pim.num_elite <= pim.population_size,
so no evaluated value is ever outside its safe range.

Files in `out_dir`:
  run.yaml          the configuration (a resumed run must match it, except generations)
  evaluations.csv   one row per finished evaluation, appended (fsync) as it completes
  generations.csv   one row per generation: best and mean reward, errors, sigma, best params
  checkpoint.pkl    the CMA-ES object (with its RNG) after the last finished generation
  best_params.yaml  the best evaluated parameters (all Table I names), a params file
  summary.yaml      at the end: the best, and the wall time of each invocation (start and
                    end UTC, per-generation seconds, the load average around it), so a
                    phase's duration has a saved output
"""

import csv
import dataclasses
import hashlib
import io
import math
import os
import pickle
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import cma
import numpy as np
import yaml

from drake_insert.common.files import WriteAtomically
from drake_insert.common.validation import ScenarioError
from drake_insert.episode.rewards import WORST_INSERTION_REWARD
from drake_insert.learning.executors import Executor, ProcessExecutor
from drake_insert.learning.objective import (
    EvaluationRecord,
    EvaluationSeed,
    Objective,
    SafeEvaluate,
    Value,
)
from drake_insert.parameters import (
    PARAMETERS,
    Defaults,
    GroupNames,
    ParameterSpec,
    RepairParams,
    SaveParams,
    ValidateParams,
)


@dataclass
class LearnConfig:
    """One learning run. `initial_params` may be partial (the rest take Table I defaults),
    e.g. LoadParams(file) of an earlier run; parameters outside the group stay fixed there."""

    group: str = "low"
    generations: int = 10
    popsize: int | None = None  # None: cma's default, 4 + ⌊3 ln n⌋
    seed: int = 0
    initial_params: dict[str, Value] = field(default_factory=dict)
    fine_tune: bool = False
    range_fraction: float = 0.2  # fine-tune box width, as a fraction of each safe range
    initial_sigma: float = 0.25  # CMA-ES step size in normalized units (box width = 1)
    # Reward of an evaluation that raised or returned a non-finite reward (default: eq. (5)
    # for an infeasible and failed insertion).
    failure_reward: float = WORST_INSERTION_REWARD


@dataclass
class LearnResult:
    """The best evaluation of a run (errors excluded). When every evaluation failed,
    best_params are the initial params, best_reward is -inf and best_generation is -1."""

    best_params: dict[str, Value]
    best_reward: float
    best_generation: int
    best_index: int
    generations: int
    num_evaluations: int
    num_errors: int


@dataclass(frozen=True)
class SearchSpace:
    """The box CMA-ES explores and its range normalization u = (x − lo) / (hi − lo).
    `fixed` holds the values of every parameter, learned or not, that candidates start from."""

    specs: tuple[ParameterSpec, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    fixed: Mapping[str, Value]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.specs)

    def ToUnit(self, params: Mapping[str, Value]) -> np.ndarray:
        x = np.array([params[p.name] for p in self.specs], dtype=float)
        return (x - np.array(self.lo)) / (np.array(self.hi) - np.array(self.lo))

    def FromUnit(self, u: Sequence[float]) -> dict[str, Value]:
        """The complete params of a candidate: clipped into the box and the safe range,
        integers rounded (as Python ints), and repaired."""
        params = dict(self.fixed)
        for p, lo, hi, ui in zip(self.specs, self.lo, self.hi, np.clip(u, 0.0, 1.0)):
            x = min(max(lo + float(ui) * (hi - lo), p.low), p.high)
            params[p.name] = min(max(int(round(x)), p.low), p.high) if p.integer else x
        return RepairParams(params)


def MakeSearchSpace(
    specs: Sequence[ParameterSpec], initial: Mapping[str, Value], range_fraction: float | None = None
) -> SearchSpace:
    """The safe ranges of `specs`, or (fine-tune) boxes of `range_fraction` of each range
    centred on its initial value and clipped to the safe range."""
    lo, hi = [], []
    for p in specs:
        if range_fraction is None:
            lo.append(float(p.low))
            hi.append(float(p.high))
        else:
            half = 0.5 * range_fraction * (p.high - p.low)
            lo.append(float(max(p.low, initial[p.name] - half)))
            hi.append(float(min(p.high, initial[p.name] + half)))
    return SearchSpace(tuple(specs), tuple(lo), tuple(hi), dict(initial))


@dataclass
class NormalSampler:
    """cma's `randn` option, backed by a private seeded numpy Generator. cma's own `seed`
    option would seed numpy's global RNG, which any in-process objective can advance;
    this one is owned by (and pickled with) the strategy, so runs are reproducible and a
    checkpoint carries its RNG state."""

    seed: int

    def __post_init__(self):
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def NewStrategy(space: SearchSpace, initial_sigma: float, popsize: int | None, seed: int) -> cma.CMAEvolutionStrategy:
    """A bounded CMA-ES in [0, 1]^n starting at the normalized initial values. Integer
    parameters keep a minimal standard deviation of 0.2 integer steps (cma's default lower
    bound for integer variables), so they do not freeze on one value."""
    minstd = [min(0.1, 0.2 / (hi - lo)) if p.integer else 0.0 for p, lo, hi in zip(space.specs, space.lo, space.hi)]
    options = {
        "bounds": [0.0, 1.0],
        "randn": NormalSampler(seed),
        "seed": float("nan"),  # do not touch numpy's global RNG (see NormalSampler)
        "minstd": minstd,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
    }
    if popsize is not None:
        options["popsize"] = popsize
    return cma.CMAEvolutionStrategy(np.clip(space.ToUnit(space.fixed), 0.0, 1.0), initial_sigma, options)


def AskCandidates(es: cma.CMAEvolutionStrategy, space: SearchSpace) -> tuple[list[np.ndarray], list[dict[str, Value]]]:
    """One generation: cma's normalized solutions (to tell back) and their decoded params."""
    solutions = es.ask()
    return solutions, [space.FromUnit(u) for u in solutions]


@dataclass
class _State:
    """What checkpoint.pkl holds: the strategy after `generations_done` generations, the
    per-generation summaries (generations.csv) and the best evaluation so far."""

    es: cma.CMAEvolutionStrategy
    generations_done: int = 0
    summaries: list[dict] = field(default_factory=list)
    best: dict | None = None


def Learn(
    objective: Objective, config: LearnConfig, out_dir: str | Path, executor: Executor | None = None, resume: bool = False
) -> LearnResult:
    """Runs CMA-ES on `objective` over `config.group` and writes the run to `out_dir`.
    `executor=None` uses a ProcessExecutor with one worker per core (started and closed
    here). `resume=True` continues a run in `out_dir` (or starts one there): it reloads the
    checkpoint, reuses every finished evaluation in evaluations.csv (same generation,
    index, seed and params), evaluates only the missing ones, and runs until
    `config.generations` generations are done."""
    names = GroupNames(config.group)
    _ValidateConfig(config)
    initial = ValidateParams({**Defaults(), **ValidateParams(config.initial_params)})
    space = MakeSearchSpace([PARAMETERS[n] for n in names], initial, config.range_fraction if config.fine_tune else None)
    metric_names = tuple(objective.metric_names)
    fresh = _State(NewStrategy(space, config.initial_sigma, config.popsize, config.seed))
    own_executor = executor is None
    executor = executor if executor is not None else ProcessExecutor()
    run_info = {
        "objective": f"{type(objective).__module__}.{type(objective).__qualname__}",
        # What defines the objective (scenario and its content, overrides, tasks or episodes,
        # their seeds) and where it runs: a resumed run must not mix two objectives.
        **ObjectiveDefinition(objective),
        "executor": type(executor).__name__,
        "metric_names": list(metric_names),
        "parameters": list(names),
        "popsize": int(fresh.es.popsize),
        **{k: v for k, v in dataclasses.asdict(config).items() if k not in ("generations", "popsize", "initial_params")},
        "initial_params": initial,
    }
    header = ["generation", "index", "seed", *names, *metric_names, "reward", "wall_time_s", "error"]

    out_dir = Path(out_dir)
    evaluations_file, generations_file = out_dir / "evaluations.csv", out_dir / "generations.csv"
    checkpoint_file = out_dir / "checkpoint.pkl"
    gen_header = ["generation", "best_reward", "mean_reward", "num_errors", "sigma", *names]
    state, finished = _OpenRunDirectory(out_dir, run_info, header, gen_header, fresh, resume)

    safe_evaluate = SafeEvaluate(objective, config.failure_reward)
    interrupted = False
    timing = _Timing.Start(executor, state.generations_done)
    earlier = _EarlierInvocations(out_dir / "summary.yaml") if resume else []
    progress = _Progress(max(0, config.generations - state.generations_done) * int(state.es.popsize))
    try:
        with open(evaluations_file, "a") as evaluations_log, open(generations_file, "a") as generations_log:
            for generation in range(state.generations_done, config.generations):
                generation_start = time.monotonic()
                solutions, candidates = AskCandidates(state.es, space)
                seeds = [EvaluationSeed(config.seed, generation, i) for i in range(len(candidates))]
                records = {}
                for i, candidate in enumerate(candidates):
                    row = finished.get((generation, i))
                    if row is not None:
                        records[i] = _RecordFromRow(row, generation, i, seeds[i], candidate, names, metric_names)
                progress.Advance(len(records), reused=True)
                todo = [i for i in range(len(candidates)) if i not in records]
                for k, record in executor.map(safe_evaluate, [(candidates[i], seeds[i]) for i in todo]):
                    i = todo[k]
                    records[i] = record
                    values = [
                        generation,
                        i,
                        seeds[i],
                        *(candidates[i][n] for n in names),
                        *(record.metrics.get(m, "") for m in metric_names),
                        record.reward,
                        record.wall_time_s,
                        record.error,
                    ]
                    _AppendLine(evaluations_log, _CsvLine(values))
                    progress.Advance(1)
                timing.Generation(generation, time.monotonic() - generation_start, len(todo), len(candidates) - len(todo))
                rewards = [records[i].reward for i in range(len(candidates))]
                state.es.tell(solutions, [-r for r in rewards])  # cma minimizes
                summary = _Summarize(generation, candidates, records, names, state.es.sigma)
                for i in range(len(candidates)):
                    if not records[i].error and (state.best is None or rewards[i] > state.best["reward"]):
                        state.best = {"reward": rewards[i], "params": candidates[i], "generation": generation, "index": i}
                state.summaries.append(summary)
                state.generations_done = generation + 1
                WriteAtomically(checkpoint_file, pickle.dumps(state))
                _AppendLine(generations_log, _CsvLine([summary[k] for k in gen_header]))
                _WriteSummary(out_dir / "summary.yaml", timing.Finish(finished=False), state.best, state, earlier)
    except KeyboardInterrupt:  # every finished evaluation is already in evaluations.csv
        interrupted = True
        raise
    finally:
        progress.Close()
        if own_executor:
            executor.terminate() if interrupted else executor.close()

    if state.best is not None:
        SaveParams(out_dir / "best_params.yaml", state.best["params"])
        best = state.best
    else:
        best = {"reward": -math.inf, "params": dict(space.fixed), "generation": -1, "index": -1}
    _WriteSummary(out_dir / "summary.yaml", timing.Finish(finished=True), best, state, earlier)
    return LearnResult(
        best_params=dict(best["params"]),
        best_reward=best["reward"],
        best_generation=best["generation"],
        best_index=best["index"],
        generations=state.generations_done,
        num_evaluations=sum(s["num_evaluations"] for s in state.summaries),
        num_errors=sum(s["num_errors"] for s in state.summaries),
    )


@dataclass
class _Timing:
    """The wall time of one invocation of Learn (a resumed run has several)."""

    started_utc: str
    start: float
    load_average_start: tuple[float, float, float]
    executor: str
    workers: int
    first_generation: int
    generations: list[dict] = field(default_factory=list)

    @classmethod
    def Start(cls, executor: Executor, first_generation: int) -> "_Timing":
        return cls(
            _UtcNow(),
            time.monotonic(),
            _LoadAverage(),
            type(executor).__name__,
            int(getattr(executor, "workers", 0) or 0),
            first_generation,
        )

    def Generation(self, generation: int, wall_time_s: float, evaluated: int, reused: int) -> None:
        self.generations.append(
            {"generation": generation, "wall_time_s": round(wall_time_s, 3), "evaluated": evaluated, "reused": reused}
        )

    def Finish(self, finished: bool) -> dict:
        """This invocation so far; finished=False while it runs (written after each generation)."""
        return {
            "finished": finished,
            "started_utc": self.started_utc,
            "finished_utc": _UtcNow(),
            "wall_time_s": round(time.monotonic() - self.start, 3),
            "executor": self.executor,
            "workers": self.workers,
            "cpu_count": os.cpu_count(),
            "load_average_start": list(self.load_average_start),
            "load_average_end": list(_LoadAverage()),
            "evaluated": sum(g["evaluated"] for g in self.generations),
            "reused": sum(g["reused"] for g in self.generations),
            "generations": self.generations,
        }


def _UtcNow() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _LoadAverage() -> tuple[float, float, float]:
    """The 1, 5 and 15 min load averages (how busy the machine was), rounded."""
    try:
        return tuple(round(x, 2) for x in os.getloadavg())  # type: ignore[return-value]
    except OSError:
        return (math.nan, math.nan, math.nan)


def _EarlierInvocations(path: Path) -> list[dict]:
    """The invocations an earlier summary.yaml holds (a resumed run keeps them)."""
    if not path.exists():
        return []
    try:
        earlier = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (yaml.YAMLError, UnicodeDecodeError):
        return []
    return list(earlier.get("invocations", [])) if isinstance(earlier, dict) else []


def _WriteSummary(path: Path, invocation: dict, best: dict | None, state: "_State", earlier: list[dict]) -> None:
    """summary.yaml: the best evaluation so far and every invocation's wall time (written
    after each generation and at the end; a stopped invocation keeps its last entry)."""
    invocations = [*earlier, invocation]
    best = best or {"reward": -math.inf, "generation": -1, "index": -1}
    summary = {
        "best_reward": float(best["reward"]),
        "best_generation": int(best["generation"]),
        "best_index": int(best["index"]),
        "generations_done": int(state.generations_done),
        "wall_time_s": round(sum(i["wall_time_s"] for i in invocations), 3),
        "invocations": invocations,
    }
    WriteAtomically(path, yaml.safe_dump(summary, sort_keys=False).encode())


def ObjectiveDefinition(objective) -> dict:
    """The objective's own description (its `Definition()`, e.g. scenario, overrides, tasks)
    plus the SHA-256 of its scenario file's content, for run.yaml."""
    definition = dict(objective.Definition()) if hasattr(objective, "Definition") else {}
    scenario = definition.get("scenario")
    if scenario:
        try:
            definition["scenario_sha256"] = hashlib.sha256(Path(scenario).read_bytes()).hexdigest()
        except OSError as e:
            raise ScenarioError(f"learn: cannot read the scenario '{scenario}': {e.strerror}") from None
    return definition


def _OpenRunDirectory(
    out_dir: Path, run_info: dict, header: list[str], gen_header: list[str], fresh: _State, resume: bool
) -> tuple[_State, dict[tuple[int, int], dict]]:
    """Starts a run in `out_dir`, or (resume) reloads its checkpoint and finished
    evaluations. Rewrites the logs to their complete lines, ready for appending, and
    returns the state and the finished evaluations by (generation, index)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    run_file, checkpoint_file = out_dir / "run.yaml", out_dir / "checkpoint.pkl"
    evaluations_file = out_dir / "evaluations.csv"
    state, lines = fresh, []
    if resume and run_file.exists():
        _CheckRunInfo(run_file, run_info)
        if checkpoint_file.exists():
            state = _LoadCheckpoint(checkpoint_file)
        lines = _ReadEvaluationLines(evaluations_file, header)
    elif any(f.exists() for f in (run_file, evaluations_file, checkpoint_file)):
        raise ScenarioError(f"learn: '{out_dir}' already holds a run; resume it or choose another directory")
    WriteAtomically(run_file, yaml.safe_dump(run_info, sort_keys=False).encode())
    WriteAtomically(evaluations_file, "".join([_CsvLine(header), *lines]).encode())
    summaries = [_CsvLine([s[k] for k in gen_header]) for s in state.summaries]
    WriteAtomically(out_dir / "generations.csv", "".join([_CsvLine(gen_header), *summaries]).encode())
    finished: dict[tuple[int, int], dict[str, str]] = {}
    for row in csv.DictReader(io.StringIO(_CsvLine(header) + "".join(lines))):
        finished.setdefault((int(row["generation"]), int(row["index"])), row)
    return state, finished


def _LoadCheckpoint(path: Path) -> "_State":
    """checkpoint.pkl, or a one-line error naming it (truncated, garbled, another file)."""
    try:
        state = pickle.loads(path.read_bytes())
    except Exception as e:  # unpickling garbage raises many kinds
        raise ScenarioError(
            f"learn: cannot resume: '{path}' is corrupted ({type(e).__name__}); "
            "remove it to redo the last generations from evaluations.csv"
        ) from None
    if not isinstance(state, _State) or not isinstance(state.generations_done, int):
        raise ScenarioError(f"learn: cannot resume: '{path}' is not a learn checkpoint ({type(state).__name__})")
    return state


def _ValidateConfig(c: LearnConfig) -> None:
    def require(ok: bool, name: str, allowed: str):
        if not ok:
            raise ScenarioError(f"learn.{name}: {getattr(c, name)!r} is not allowed; expected {allowed}")

    def is_int(v) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    require(is_int(c.generations) and c.generations >= 1, "generations", "an integer >= 1")
    require(c.popsize is None or (is_int(c.popsize) and c.popsize >= 2), "popsize", "an integer >= 2 or None")
    require(is_int(c.seed) and c.seed >= 0, "seed", "an integer >= 0")
    require(0.0 < c.range_fraction <= 1.0, "range_fraction", "a fraction in (0, 1]")
    require(0.0 < c.initial_sigma <= 1.0, "initial_sigma", "a value in (0, 1] (normalized units)")
    require(math.isfinite(c.failure_reward), "failure_reward", "a finite reward")


def _CheckRunInfo(run_file: Path, run_info: dict) -> None:
    try:
        saved = yaml.safe_load(run_file.read_text(encoding="utf-8")) or {}
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        raise ScenarioError(f"learn: cannot resume: '{run_file}' is corrupted ({type(e).__name__})") from None
    if not isinstance(saved, dict):
        raise ScenarioError(f"learn: cannot resume: '{run_file}' holds no run settings")
    for key, value in run_info.items():
        if saved.get(key) != value:
            raise ScenarioError(
                f"learn: cannot resume '{run_file.parent}': {key} is {value!r} here but {saved.get(key)!r} in run.yaml"
            )


def _CsvLine(values: Sequence) -> str:
    """One CSV record on one physical line; floats at full precision (repr round-trips)."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([repr(v) if isinstance(v, float) else v for v in values])
    return buffer.getvalue()


def _AppendLine(log: TextIO, line: str) -> None:
    log.write(line)
    log.flush()
    os.fsync(log.fileno())


def _ReadEvaluationLines(path: Path, header: Sequence[str]) -> list[str]:
    """The complete data lines of evaluations.csv. A last line without its newline (a run
    killed while writing it) is dropped; every record is one line (errors are one line)."""
    if not path.exists():
        return []
    try:
        lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    except UnicodeDecodeError as e:
        line = path.read_bytes()[: e.start].count(b"\n") + 1
        raise ScenarioError(f"learn: cannot resume: '{path}' line {line} is not UTF-8 text") from None
    if lines and not lines[-1].endswith("\n"):
        dropped = lines.pop()
        print(
            f"learn: '{path}' line {len(lines) + 1} was cut short by a stopped run and is evaluated again: {dropped[:60]!r}",
            file=sys.stderr,
        )
    if not lines:
        return []
    found = next(csv.reader(lines[:1]))
    if found != list(header):
        raise ScenarioError(f"learn: cannot resume: '{path}' has columns {found}, expected {list(header)}")
    for number, fields in enumerate(csv.reader(lines[1:]), start=2):
        if len(fields) != len(header):
            raise ScenarioError(f"learn: cannot resume: '{path}' line {number} has {len(fields)} fields, expected {len(header)}")
        for column, text in zip(header, fields):
            problem = _FieldProblem(column, text)
            if problem:
                raise ScenarioError(f"learn: cannot resume: '{path}' line {number}: {column} is {text!r}, {problem}")
    return lines[1:]


def _FieldProblem(column: str, text: str) -> str:
    """Why a field of evaluations.csv cannot be read back ('' when it can)."""
    if column == "error":
        return ""
    integer = column in ("generation", "index", "seed") or (column in PARAMETERS and PARAMETERS[column].integer)
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        if text == "" and column not in PARAMETERS and column not in ("generation", "index", "seed", "reward", "wall_time_s"):
            return ""  # a metric that a failed evaluation did not report
        return "not an integer" if integer else "not a number"
    if column in ("generation", "index", "seed") and value < 0:
        return "negative"
    if column in PARAMETERS and not PARAMETERS[column].low <= value <= PARAMETERS[column].high:
        return f"outside the range [{PARAMETERS[column].low}, {PARAMETERS[column].high}]"
    return ""


def _RecordFromRow(
    row: Mapping[str, str],
    generation: int,
    index: int,
    seed: int,
    candidate: Mapping[str, Value],
    names: Sequence[str],
    metric_names: Sequence[str],
) -> EvaluationRecord:
    """A finished evaluation from evaluations.csv, after checking it is this candidate."""
    logged = {n: (int(row[n]) if PARAMETERS[n].integer else float(row[n])) for n in names}
    if int(row["seed"]) != seed or any(logged[n] != candidate[n] for n in names):
        raise ScenarioError(
            f"learn: cannot resume: evaluations.csv generation {generation} index {index} is not this run's "
            f"candidate (seed or params differ); the directory holds another run"
        )
    metrics = {m: float(row[m]) for m in metric_names if row[m] != ""}
    return EvaluationRecord(float(row["reward"]), metrics, float(row["wall_time_s"]), row["error"])


def _Summarize(
    generation: int,
    candidates: Sequence[Mapping[str, Value]],
    records: Mapping[int, EvaluationRecord],
    names: Sequence[str],
    sigma: float,
) -> dict:
    rewards = [records[i].reward for i in range(len(candidates))]
    best = int(np.argmax(rewards))
    return {
        "generation": generation,
        "best_reward": rewards[best],
        "mean_reward": float(np.mean(rewards)),
        "num_errors": sum(1 for r in records.values() if r.error),
        "num_evaluations": len(rewards),
        "sigma": float(sigma),
        **{n: candidates[best][n] for n in names},
    }


class _Progress:
    """A one-line progress bar with ETA on stderr, drawn only when stderr is a terminal."""

    def __init__(self, total: int, stream: TextIO | None = None):
        # sys.stderr at call time, not at import (a redirected or replaced stderr would stay bound).
        self.total, self.done, self.evaluated, self.stream = total, 0, 0, stream or sys.stderr
        self.enabled = total > 0 and self.stream.isatty()
        self.start = time.monotonic()

    def Advance(self, n: int, reused: bool = False) -> None:
        self.done += n
        self.evaluated += 0 if reused else n
        if not self.enabled or n == 0:
            return
        elapsed = time.monotonic() - self.start
        eta = f"{elapsed / self.evaluated * (self.total - self.done):.0f} s" if self.evaluated else "?"
        filled = int(30 * self.done / self.total)
        self.stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} evaluations, ETA {eta} ")
        self.stream.flush()

    def Close(self) -> None:
        if self.enabled and self.done:
            self.stream.write("\n")
            self.stream.flush()
