"""Safe Learning Module: Table I registry, params files, rewards (eq. 5, 6), the CMA-ES
learner (bounds, integers, convergence, logs, resume) and its executors."""

import csv
import dataclasses
import importlib.util
import io
import math
import os
import pickle
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from drake_insert.common.validation import ScenarioError
from drake_insert.episode.rewards import WORST_INSERTION_REWARD, InsertionReward, PimReward
from drake_insert.learning.cmaes import AskCandidates, Learn, LearnConfig, MakeSearchSpace, NewStrategy
from drake_insert.learning.executors import MakeExecutor, ProcessExecutor, RayExecutor, SerialExecutor
from drake_insert.learning.objective import Evaluation, EvaluationSeed
from drake_insert.learning.synthetic import CpuBoundSphere, ShiftedSphere, SphereOptimum
from drake_insert.parameters import (
    GROUPS,
    PARAMETERS,
    ApplyParams,
    Defaults,
    LoadParams,
    PaperValues,
    ParameterSpec,
    SaveParams,
    ValidateParams,
)

LOW, PIM = GROUPS["low"], GROUPS["pim"]


def Rows(out_dir: Path) -> list[dict]:
    """evaluations.csv in (generation, index) order, without the wall time."""
    with open(out_dir / "evaluations.csv") as f:
        rows = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(f)]
    return sorted(rows, key=lambda r: (int(r["generation"]), int(r["index"])))


def GenerationRows(out_dir: Path) -> list[dict]:
    with open(out_dir / "generations.csv") as f:
        return list(csv.DictReader(f))


# ---------------------------------------------------------------- registry and params files


def test_registry_is_table_i():
    expected = {  # name: (default, low, high, integer, paper result)
        "occt.v_Q": (10, 0, 20, False, 13.102),
        "occt.v_S": (100, 90, 110, False, 91.605),
        "occt.horizon_s": (1, 0.75, 3, False, 0.75),
        "occt.rate_hz": (10, 5, 20, False, 9.278),
        "sia.alignment_offset_m": (0.015, 0.005, 0.025, False, 0.0056),
        "pim.num_samples": (500, 5, 1000, True, 334),
        "pim.num_generations": (10, 2, 20, True, 2),
        "pim.population_size": (50, 3, 100, True, 44),
        "pim.num_elite": (15, 3, 30, True, 15),
        "pim.sigma_x_m": (0.0003, 0.00001, 0.0005, False, 0.000405),
        "pim.sigma_y_m": (0.0003, 0.00001, 0.0005, False, 0.000363),
    }
    assert list(PARAMETERS) == list(expected)
    for name, (default, low, high, integer, result) in expected.items():
        p = PARAMETERS[name]
        assert (p.default, p.low, p.high, p.integer, p.paper_value) == (default, low, high, integer, result), name
        assert isinstance(p.default, int) == integer and p.low <= p.default <= p.high
        assert p.config_path == name and p.units  # the name is its Scenario field
    assert set(LOW) == {n for n in expected if not n.startswith("pim.")} and len(LOW) == 5
    # The PIM phase learns the search; the prior Σ is the camera's there, tuned in the fine-tune.
    search = {"pim.num_samples", "pim.num_generations", "pim.population_size", "pim.num_elite"}
    assert set(PIM) == search and {"pim.sigma_x_m", "pim.sigma_y_m"} <= set(GROUPS["all"])
    assert GROUPS["all"] == tuple(expected)
    ValidateParams(Defaults())
    ValidateParams(PaperValues())


def test_docs_table_matches_the_registry():
    doc = (Path(__file__).parent.parent / "docs" / "SLM.md").read_text()
    rows = [
        line.split("|")[1:-1]
        for line in doc.splitlines()
        if line.startswith("| `occt.") or line.startswith("| `sia.") or line.startswith("| `pim.")
    ]
    assert [r[0].strip().strip("`") for r in rows] == list(PARAMETERS)
    for name, default, safe_range, kind, _, result in rows:
        p = PARAMETERS[name.strip().strip("`")]
        low, high = (float(v) for v in safe_range.strip(" []").split(","))
        assert (float(default), low, high, float(result)) == (p.default, p.low, p.high, p.paper_value)
        assert kind.strip() == ("int" if p.integer else "float")


def test_registry_defaults_are_the_scenario_defaults_and_params_apply_to_a_scenario():
    from drake_insert.scenario import LoadScenario, Scenario

    def Field(scenario, path):
        group, name = path.split(".")
        return getattr(getattr(scenario, group), name)

    default = Scenario()
    assert {n: Field(default, p.config_path) for n, p in PARAMETERS.items()} == Defaults()
    learned = ApplyParams(LoadScenario(None), PaperValues())
    assert {n: Field(learned, p.config_path) for n, p in PARAMETERS.items()} == PaperValues()
    with pytest.raises(ScenarioError, match=r"occt\.v_Q: 99\.0"):
        ApplyParams(LoadScenario(None), {"occt.v_Q": 99.0})


def test_params_file_round_trip(tmp_path):
    params = {**PaperValues(), "occt.v_Q": 12.345678901234567}
    SaveParams(tmp_path / "p.yaml", params)
    loaded = LoadParams(tmp_path / "p.yaml")
    assert loaded == params
    assert all(type(loaded[n]) is int for n in PIM[:4]) and type(loaded["occt.v_Q"]) is float
    assert [p.name for p in tmp_path.iterdir()] == ["p.yaml"]  # no temporary file left behind
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "p.yaml").stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's private 0600
    (tmp_path / "partial.yaml").write_text("occt.v_Q: 3\npim.num_samples: 7\n")
    assert LoadParams(tmp_path / "partial.yaml") == {"occt.v_Q": 3.0, "pim.num_samples": 7}


@pytest.mark.parametrize(
    "params, fragments",
    [
        ({"occt.v_Q": 25.0}, ["occt.v_Q", "25.0", "[0.0, 20.0]"]),
        ({"occt.horizon_s": 0.5}, ["occt.horizon_s", "0.5", "[0.75, 3.0]"]),
        ({"pim.num_samples": 2.5}, ["pim.num_samples", "2.5", "an integer", "[5, 1000]"]),
        ({"pim.num_samples": 4}, ["pim.num_samples", "4", "[5, 1000]"]),
        ({"pim.sigma_x_m": math.nan}, ["pim.sigma_x_m", "nan"]),
        ({"pim.num_elite": True}, ["pim.num_elite", "True"]),
        ({"occt.v_R": 1.0}, ["occt.v_R", "unknown parameter"]),
        ({"pim.population_size": 10}, ["pim.population_size", "10", "pim.num_elite (15)"]),
        ({"pim.num_elite": 30, "pim.population_size": 20}, ["pim.num_elite", "30", "<= pim.population_size (20)"]),
    ],
)
def test_bad_params_give_one_line_errors(tmp_path, params, fragments):
    with pytest.raises(ScenarioError) as e:
        ValidateParams(params)
    message = str(e.value)
    assert "\n" not in message and all(f in message for f in fragments), message
    # The same error from a params file, and SaveParams refuses to write it.
    path = tmp_path / "bad.yaml"
    path.write_text("".join(f"{k}: {'.nan' if isinstance(v, float) and math.isnan(v) else v}\n" for k, v in params.items()))
    with pytest.raises(ScenarioError, match=next(iter(params)).replace(".", r"\.")):
        LoadParams(path)
    with pytest.raises(ScenarioError):
        SaveParams(tmp_path / "out.yaml", params)
    assert not (tmp_path / "out.yaml").exists()


def test_unreadable_params_files(tmp_path):
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    (tmp_path / "broken.yaml").write_text("occt.v_Q: [1\n")
    for name, fragment in [("list.yaml", "mapping"), ("broken.yaml", "not valid YAML"), ("missing.yaml", "cannot read")]:
        with pytest.raises(ScenarioError, match=fragment) as e:
            LoadParams(tmp_path / name)
        assert "\n" not in str(e.value)


def test_rewards_are_eq_5_and_6():
    assert InsertionReward(2.0, 1, 15.0, False, False) == pytest.approx(-4 - 10 - 1.5)
    assert InsertionReward(2.0, 1, 15.0, True, True) == pytest.approx(-15.5 - 200)
    assert InsertionReward(0.0, 0, 0.0, False, False) == 0.0
    assert WORST_INSERTION_REWARD == -200.0
    assert PimReward(False, 3, 0.25) == pytest.approx(-6.25)
    assert PimReward(True, 20, 0.5) == pytest.approx(-100 - 40 - 0.5)
    # Fewer trials is better; a failure costs more than the whole trial budget.
    assert PimReward(False, 2, 0.1) > PimReward(False, 3, 0.1) > PimReward(True, 1, 0.1)


# ---------------------------------------------------------------- learner


def test_learner_converges_to_a_known_optimum(tmp_path):
    optimum = {"occt.v_Q": 13.1, "occt.v_S": 92.0, "occt.horizon_s": 0.9, "occt.rate_hz": 9.3, "sia.alignment_offset_m": 0.006}
    result = Learn(
        ShiftedSphere(optimum), LearnConfig(group="low", generations=30, popsize=8, seed=3), tmp_path, executor=SerialExecutor()
    )
    generations = GenerationRows(tmp_path)
    assert result.generations == 30 and len(generations) == 30 and result.num_evaluations == 240
    assert float(generations[0]["mean_reward"]) < -0.3  # the defaults are far from this optimum
    # Within 3 % of each range of the optimum (sum of squared normalized errors < 1e-3).
    assert result.best_reward > -1e-3
    for name, target in optimum.items():
        p = PARAMETERS[name]
        assert abs(result.best_params[name] - target) < 0.03 * (p.high - p.low), name
    assert result.best_params == LoadParams(tmp_path / "best_params.yaml")
    # Parameters outside the group stay at their defaults.
    assert all(result.best_params[n] == Defaults()[n] for n in PIM)


@st.composite
def SearchProblems(draw):
    specs, initial = [], {}
    for i in range(draw(st.integers(2, 5))):
        integer = draw(st.booleans())
        if integer:
            low = draw(st.integers(-50, 50))
            high = low + draw(st.integers(1, 200))
        else:
            low = draw(st.floats(-1e3, 1e3))
            high = low + draw(st.floats(1e-6, 1e3))
        name = f"p{i}"
        specs.append(ParameterSpec(name, "test", low, low, high, integer, "1", name, low, ""))
        u = draw(st.floats(0, 1))
        initial[name] = int(round(low + u * (high - low))) if integer else min(high, low + u * (high - low))
    fraction = draw(st.none() | st.floats(0.01, 1.0))
    return specs, initial, fraction, draw(st.integers(0, 2**31)), draw(st.floats(0.05, 1.0))


@settings(max_examples=40, deadline=None)
@given(SearchProblems())
def test_candidates_stay_in_safe_range_and_integers_stay_integers(problem):
    specs, initial, fraction, seed, sigma = problem
    space = MakeSearchSpace(specs, initial, fraction)
    es = NewStrategy(space, sigma, popsize=6, seed=seed)
    target = np.random.default_rng(seed).uniform(-0.5, 1.5, len(specs))  # optimum possibly outside the box
    for _ in range(4):
        solutions, candidates = AskCandidates(es, space)
        for candidate in candidates:
            for p, lo, hi in zip(specs, space.lo, space.hi):
                value = candidate[p.name]
                assert p.low <= value <= p.high
                if p.integer:
                    assert type(value) is int and math.ceil(lo - 0.5) <= value <= math.floor(hi + 0.5)
                else:
                    assert type(value) is float and lo <= value <= hi
        es.tell(solutions, [float(np.sum((np.asarray(s) - target) ** 2)) for s in solutions])


@settings(max_examples=15, deadline=None)
@given(st.sampled_from(list(GROUPS)), st.floats(0.01, 1.0), st.integers(0, 2**31), st.floats(0, 1))
def test_fine_tune_candidates_stay_in_their_box(group, fraction, seed, u):
    initial = {n: PARAMETERS[n].low + u * (PARAMETERS[n].high - PARAMETERS[n].low) for n in GROUPS[group]}
    initial = {n: int(round(v)) if PARAMETERS[n].integer else v for n, v in initial.items()}
    initial = {**Defaults(), **initial}
    initial["pim.num_elite"] = min(initial["pim.num_elite"], initial["pim.population_size"])
    space = MakeSearchSpace([PARAMETERS[n] for n in GROUPS[group]], initial, fraction)
    es = NewStrategy(space, 0.5, None, seed)
    for _ in range(3):
        solutions, candidates = AskCandidates(es, space)
        for c in candidates:
            ValidateParams(c)  # in range, right types, num_elite <= population_size
            for name in GROUPS[group]:
                p = PARAMETERS[name]
                half = 0.5 * fraction * (p.high - p.low) + (0.5 if p.integer else 0.0)
                assert abs(c[name] - initial[name]) <= half + 1e-12 * (p.high - p.low), name
        es.tell(solutions, list(np.random.default_rng(seed).normal(size=len(solutions))))


def test_sampling_is_seeded_and_independent_of_numpy_global_rng():
    space = MakeSearchSpace([PARAMETERS[n] for n in LOW], Defaults())

    def Candidates(seed, disturb):
        es, asked = NewStrategy(space, 0.25, 8, seed), []
        for _ in range(3):
            if disturb:  # what an in-process objective using np.random would do
                np.random.seed(99)
                np.random.standard_normal(17)
            solutions, candidates = AskCandidates(es, space)
            asked += candidates
            es.tell(solutions, [sum(s) for s in solutions])
        return asked

    assert Candidates(5, disturb=False) == Candidates(5, disturb=True)
    assert Candidates(5, disturb=False) != Candidates(6, disturb=False)


@dataclass
class TypeCheckingSphere(ShiftedSphere):
    """Raises when an integer parameter arrives as anything but a Python int."""

    def evaluate(self, params, seed):
        for name in PIM:
            if PARAMETERS[name].integer and type(params[name]) is not int:
                raise TypeError(f"{name} is {type(params[name]).__name__}")
        assert params["pim.num_elite"] <= params["pim.population_size"]
        return super().evaluate(params, seed)


def test_integer_parameters_are_evaluated_and_logged_as_ints(tmp_path):
    optimum = {"pim.num_samples": 334, "pim.num_generations": 2, "pim.population_size": 10, "pim.num_elite": 30}
    result = Learn(
        TypeCheckingSphere(optimum), LearnConfig(group="pim", generations=8, seed=2), tmp_path, executor=SerialExecutor()
    )
    rows = Rows(tmp_path)
    assert result.num_errors == 0 and all(r["error"] == "" for r in rows)
    for name in PIM[:4]:
        values = [r[name] for r in rows]
        assert all(v.lstrip("-").isdigit() for v in values), name  # written as integers
        assert all(PARAMETERS[name].low <= int(v) <= PARAMETERS[name].high for v in values)
    # The optimum asks for more elite than population: repaired, never evaluated.
    assert all(int(r["pim.num_elite"]) <= int(r["pim.population_size"]) for r in rows)
    assert isinstance(result.best_params["pim.num_samples"], int)


@dataclass
class FlakySphere(ShiftedSphere):
    """Raises for large v_Q and returns NaN for small v_S: both must be logged and penalized."""

    def evaluate(self, params, seed):
        if params["occt.v_Q"] > 12.0:
            raise ValueError(f"planner diverged\nat v_Q = {params['occt.v_Q']:.2f}")
        if params["occt.v_S"] < 97.0:
            return Evaluation(reward=math.nan, metrics={"distance": 1.0})
        return super().evaluate(params, seed)


def test_failing_evaluations_are_recorded_penalized_and_the_run_continues(tmp_path):
    config = LearnConfig(group="low", generations=5, popsize=8, seed=4, failure_reward=-123.0)
    result = Learn(FlakySphere(SphereOptimum(LOW, 0.7)), config, tmp_path, executor=SerialExecutor())
    rows = Rows(tmp_path)
    raised = [r for r in rows if r["error"].startswith("ValueError: planner diverged at v_Q")]
    nan = [r for r in rows if r["error"].startswith("non-finite reward")]
    ok = [r for r in rows if r["error"] == ""]
    assert raised and nan and ok and len(rows) == 40 and result.generations == 5
    assert all(float(r["reward"]) == -123.0 for r in raised + nan)
    assert all(float(r["occt.v_Q"]) > 12.0 for r in raised)
    assert result.num_errors == len(raised) + len(nan)
    assert sum(int(g["num_errors"]) for g in GenerationRows(tmp_path)) == result.num_errors
    # The best is the best evaluation that worked.
    assert result.best_reward == max(float(r["reward"]) for r in ok)
    assert result.best_params["occt.v_Q"] <= 12.0


def test_bad_configurations_are_refused(tmp_path):
    objective = ShiftedSphere(SphereOptimum(LOW))
    with pytest.raises(ScenarioError, match="group: 'high'"):
        Learn(objective, LearnConfig(group="high"), tmp_path / "a", executor=SerialExecutor())
    with pytest.raises(ScenarioError, match=r"occt\.v_Q: 30\.0"):
        Learn(objective, LearnConfig(initial_params={"occt.v_Q": 30.0}), tmp_path / "b", executor=SerialExecutor())
    with pytest.raises(ScenarioError, match=r"learn\.range_fraction"):
        Learn(objective, LearnConfig(fine_tune=True, range_fraction=0.0), tmp_path / "c", executor=SerialExecutor())
    Learn(objective, LearnConfig(generations=1, seed=1), tmp_path / "d", executor=SerialExecutor())
    with pytest.raises(ScenarioError, match="already holds a run"):
        Learn(objective, LearnConfig(generations=1, seed=1), tmp_path / "d", executor=SerialExecutor())
    with pytest.raises(ScenarioError, match="seed is 2 here but 1"):
        Learn(objective, LearnConfig(generations=2, seed=2), tmp_path / "d", executor=SerialExecutor(), resume=True)


def test_fine_tune_explores_a_box_around_the_initial_values(tmp_path):
    initial = PaperValues()  # occt.horizon_s = 0.75 is at its lower bound: the box is clipped there
    config = LearnConfig(group="all", generations=3, seed=5, initial_params=initial, fine_tune=True, range_fraction=0.2)
    Learn(ShiftedSphere(SphereOptimum(GROUPS["all"], 1.0)), config, tmp_path, executor=SerialExecutor())
    rows = Rows(tmp_path)
    for name in GROUPS["all"]:
        p = PARAMETERS[name]
        values = [float(r[name]) for r in rows]
        half = 0.1 * (p.high - p.low) + (0.5 if p.integer else 0.0)
        assert all(max(p.low, initial[name] - half) <= v <= min(p.high, initial[name] + half) for v in values), name
    assert min(float(r["occt.horizon_s"]) for r in rows) >= 0.75


# ---------------------------------------------------------------- resume


@dataclass
class CountingSphere(ShiftedSphere):
    """Counts its calls (serial executor only); raises Interrupt after `stop_after` calls."""

    calls: int = 0
    stop_after: int | None = None

    def evaluate(self, params, seed):
        if self.stop_after is not None and self.calls >= self.stop_after:
            raise Interrupt
        self.calls += 1
        return super().evaluate(params, seed)


class Interrupt(BaseException):
    """Stands for the process being stopped (not an evaluation error, so not caught)."""


def _Objective(**kwargs):
    return CountingSphere(SphereOptimum(PIM, 0.3), noise_std=0.01, **kwargs)


CONFIG = LearnConfig(group="pim", popsize=6, seed=7)


def test_resume_after_the_second_generation_equals_an_uninterrupted_run(tmp_path):
    full = Learn(_Objective(), dataclasses.replace(CONFIG, generations=4), tmp_path / "full", executor=SerialExecutor())
    Learn(_Objective(), dataclasses.replace(CONFIG, generations=2), tmp_path / "cut", executor=SerialExecutor())
    assert pickle.loads((tmp_path / "cut" / "checkpoint.pkl").read_bytes()).generations_done == 2
    objective = _Objective()
    resumed = Learn(
        objective, dataclasses.replace(CONFIG, generations=4), tmp_path / "cut", executor=SerialExecutor(), resume=True
    )
    assert objective.calls == 2 * 6  # only generations 3 and 4 ran
    assert Rows(tmp_path / "cut") == Rows(tmp_path / "full") and len(Rows(tmp_path / "full")) == 24
    assert GenerationRows(tmp_path / "cut") == GenerationRows(tmp_path / "full")
    assert resumed == full
    assert (tmp_path / "cut" / "best_params.yaml").read_text() == (tmp_path / "full" / "best_params.yaml").read_text()


def test_resume_mid_generation_does_not_repeat_finished_evaluations(tmp_path):
    full = Learn(_Objective(), dataclasses.replace(CONFIG, generations=4), tmp_path / "full", executor=SerialExecutor())
    out = tmp_path / "cut"
    Learn(_Objective(), dataclasses.replace(CONFIG, generations=2), out, executor=SerialExecutor())
    # Generation 3 stops after 4 of its 6 evaluations; no checkpoint for it.
    with pytest.raises(Interrupt):
        Learn(_Objective(stop_after=4), dataclasses.replace(CONFIG, generations=4), out, executor=SerialExecutor(), resume=True)
    assert len(Rows(out)) == 2 * 6 + 4 and len(GenerationRows(out)) == 2
    assert pickle.loads((out / "checkpoint.pkl").read_bytes()).generations_done == 2
    with open(out / "evaluations.csv", "a") as f:
        f.write("2,4,12345,50")  # a row cut short by kill -9 while it was written
    objective = _Objective()
    resumed = Learn(objective, dataclasses.replace(CONFIG, generations=4), out, executor=SerialExecutor(), resume=True)
    assert objective.calls == (6 - 4) + 6
    assert Rows(out) == Rows(tmp_path / "full")
    assert GenerationRows(out) == GenerationRows(tmp_path / "full")
    assert resumed == full
    # summary.yaml: the wall time of each finished invocation (the interrupted one wrote none).
    summary = yaml.safe_load((out / "summary.yaml").read_text())
    first, last = summary["invocations"]
    assert (first["evaluated"], first["reused"]) == (12, 0) and [g["generation"] for g in first["generations"]] == [0, 1]
    assert (last["evaluated"], last["reused"]) == (8, 4) and [g["generation"] for g in last["generations"]] == [2, 3]
    assert summary["wall_time_s"] == pytest.approx(first["wall_time_s"] + last["wall_time_s"], abs=2e-3)
    assert last["wall_time_s"] >= sum(g["wall_time_s"] for g in last["generations"]) - 2e-3
    assert summary["best_reward"] == full.best_reward and summary["generations_done"] == 4
    assert first["finished"] and last["finished"]
    assert last["executor"] == "SerialExecutor" and last["workers"] == 1 and len(last["load_average_end"]) == 3


KILL_SCRIPT = """
import sys
from drake_insert.learning.cmaes import Learn, LearnConfig
from drake_insert.learning.executors import SerialExecutor
from drake_insert.learning.synthetic import CpuBoundSphere, SphereOptimum
from drake_insert.parameters import GROUPS
Learn(CpuBoundSphere(SphereOptimum(GROUPS["low"]), noise_std=0.01, work_iterations=150_000),
      LearnConfig(group="low", generations=6, popsize=6, seed=11), sys.argv[1], executor=SerialExecutor())
"""


@pytest.mark.slow
def test_resume_after_kill_9_equals_an_uninterrupted_run(tmp_path):
    objective = CpuBoundSphere(SphereOptimum(LOW), noise_std=0.01, work_iterations=150_000)
    config = LearnConfig(group="low", generations=6, popsize=6, seed=11)
    full = Learn(objective, config, tmp_path / "full", executor=SerialExecutor())
    out = tmp_path / "killed"
    process = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(out)])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        log = out / "evaluations.csv"
        if log.exists() and log.read_text().count("\n") >= 1 + 6 * 2 + 3:  # inside generation 3
            break
        time.sleep(0.005)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL  # it was killed, not finished
    done_before = len(Rows(out))
    assert 6 * 2 + 3 <= done_before < 36
    resumed = Learn(objective, config, out, executor=SerialExecutor(), resume=True)
    assert Rows(out) == Rows(tmp_path / "full")
    assert resumed == full


# ---------------------------------------------------------------- executors


@pytest.fixture(scope="module")
def process_pool():
    """One pool of two spawned workers for the tests below (start-up is paid once)."""
    with ProcessExecutor(2) as pool:
        yield pool


def test_executors_yield_every_result_with_its_index(process_pool):
    assert sorted(process_pool.map(abs, [(-i,) for i in range(7)])) == [(i, i) for i in range(7)]
    assert list(SerialExecutor().map(lambda x: x * x, [(i,) for i in range(7)])) == [(i, i * i) for i in range(7)]


def test_evaluation_seeds_depend_only_on_run_generation_and_index():
    seeds = {EvaluationSeed(7, g, i) for g in range(20) for i in range(50)}
    assert len(seeds) == 1000
    assert EvaluationSeed(7, 3, 4) == EvaluationSeed(7, 3, 4) != EvaluationSeed(8, 3, 4)


def test_serial_and_process_pool_give_identical_evaluations(tmp_path, process_pool):
    objective = ShiftedSphere(SphereOptimum(PIM, 0.3), noise_std=0.05)  # the noise comes from the seeds
    config = LearnConfig(group="pim", generations=3, popsize=6, seed=13)
    serial = Learn(objective, config, tmp_path / "serial", executor=SerialExecutor())
    pooled = Learn(objective, config, tmp_path / "pool", executor=process_pool)
    rows = Rows(tmp_path / "serial")
    assert len(rows) == 18 and len({r["noise"] for r in rows}) == 18
    assert Rows(tmp_path / "pool") == rows
    assert pooled == serial


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed (pip install ray)")
@pytest.mark.slow
def test_ray_with_two_local_workers_matches_serial(tmp_path):
    objective = ShiftedSphere(SphereOptimum(PIM, 0.3), noise_std=0.05)
    config = LearnConfig(group="pim", generations=2, popsize=6, seed=13)
    serial = Learn(objective, config, tmp_path / "serial", executor=SerialExecutor())
    with RayExecutor(workers=2) as ray_executor:
        on_ray = Learn(objective, config, tmp_path / "ray", executor=ray_executor)
        import ray

        assert ray.util.get_node_ip_address() == "127.0.0.1"  # the local cluster stays on loopback
        assert ray.cluster_resources()["CPU"] == 2
    assert Rows(tmp_path / "ray") == Rows(tmp_path / "serial") and len(Rows(tmp_path / "ray")) == 12
    assert on_ray == serial


def test_executors_by_name():
    assert isinstance(MakeExecutor("serial"), SerialExecutor)
    assert MakeExecutor("process", workers=3).workers == 3
    assert isinstance(MakeExecutor("ray", workers=2), RayExecutor)  # not started until used
    with pytest.raises(ScenarioError, match="'dask' is not an executor"):
        MakeExecutor("dask")


def test_progress_bar_only_on_a_terminal():
    from drake_insert.learning.cmaes import _Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    terminal, pipe = Terminal(), io.StringIO()
    for stream in (terminal, pipe):
        progress = _Progress(10, stream)
        progress.Advance(3, reused=True)
        progress.Advance(2)
        progress.Close()
    assert "5/10 evaluations, ETA" in terminal.getvalue() and terminal.getvalue().endswith("\n")
    assert pipe.getvalue() == ""


def test_fine_tuning_tasks_collide_at_the_perceived_pose_but_can_be_inserted():
    from drake_insert.cell.components import tolerance_m
    from drake_insert.episode.tasks import Task
    from drake_insert.learning.objectives import InfeasibleNominalInstance
    from drake_insert.scenario import LoadScenario

    scenario = LoadScenario()
    delta = tolerance_m(scenario.component, scenario.board)
    for seed in range(20):
        task = Task.FromInstance(InfeasibleNominalInstance(scenario, seed))
        assert not task.feasible(np.zeros(2), delta) and task.insertable(delta)
    a, b = InfeasibleNominalInstance(scenario, 3), InfeasibleNominalInstance(scenario, 3)
    assert np.array_equal(a.pin_offsets_m, b.pin_offsets_m) and np.array_equal(a.perception_error_m, b.perception_error_m)
