"""PIM (probabilistic inference of the next insertion pose), its baselines and the geometric
task simulator. Distances in metres; delta = 0.2 mm is the radial tolerance of the cell."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drake_insert.cell.components import ComponentInstance, DefectModel, feasible_offsets, tolerance_m
from drake_insert.episode.tasks import RunTask, SampleTasks, Task
from drake_insert.experiments.pim_bench import RunPimBench
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.baselines import RandomPolicy, SpiralPolicy
from drake_insert.systems.pim.config import PAPER_LEARNED_PIM, PimConfig
from drake_insert.systems.pim.factory import MakePolicy
from drake_insert.systems.pim.posterior import TolerancePosterior, tip_offsets
from drake_insert.systems.pim.search import GreedyReferencePolicy, PimPolicy

MM = 1e-3


@pytest.fixture(scope="module")
def scenario():
    return LoadScenario()


@pytest.fixture(scope="module")
def delta_m(scenario):
    return tolerance_m(scenario.component, scenario.board)


def perfect_scenario():
    """No bent pins, perfect perception: every task is e = 0, d = 0."""
    return LoadScenario(overrides=["defects.p_bend=0.0", "perception.sigma_x_m=0.0", "perception.sigma_y_m=0.0"])


def small_pim(scenario, **overrides):
    """A cheap PIM for property tests (the paper's learned search with fewer samples)."""
    kw = dict(PAPER_LEARNED_PIM, num_samples=120)
    kw.update(overrides)
    return PimPolicy(PimConfig(**kw), scenario.component, scenario.board, scenario.defects)


# --- the geometric task simulator -------------------------------------------------------


def test_board_error_is_minus_perception_error_and_the_socket_must_follow_the_true_board(delta_m):
    # The camera sees the board 0.25 mm too far along +x: the true holes are at -0.25 mm.
    instance = ComponentInstance(pin_offsets_m=np.zeros((8, 2)), perception_error_m=np.array([0.25 * MM, 0.0]))
    task = Task.FromInstance(instance)
    np.testing.assert_array_equal(task.board_error_m, [-0.25 * MM, 0.0])
    assert task.feasible(np.array([-0.25 * MM, 0.0]), delta_m)
    assert not task.feasible(np.zeros(2), delta_m)  # 0.25 mm > delta = 0.2 mm
    assert not task.feasible(np.array([0.25 * MM, 0.0]), delta_m)
    assert task.insertable(delta_m)


def test_a_bent_pin_moves_the_feasible_set_against_the_bend(delta_m):
    # Pin 3 bent by +0.3 mm in x, perfect perception: pin 3 needs x in [-0.5, -0.1] mm, the
    # others x in [-0.2, 0.2] mm, so -0.15 mm works and the nominal pose does not.
    pins = np.zeros((8, 2))
    pins[3] = [0.3 * MM, 0.0]
    task = Task(pins, np.zeros(2))
    assert task.feasible(np.array([-0.15 * MM, 0.0]), delta_m)
    assert not task.feasible(np.zeros(2), delta_m)
    assert not task.feasible(np.array([0.15 * MM, 0.0]), delta_m)
    assert task.insertable(delta_m)
    # A second pin bent the other way: the tips span 0.6 mm > 2 delta, nothing fits.
    pins[5] = [-0.3 * MM, 0.0]
    assert not Task(pins, np.array([0.05 * MM, -0.02 * MM])).insertable(delta_m)


def test_insertable_agrees_with_a_dense_search_for_a_feasible_pose(scenario, delta_m):
    heavy = LoadScenario(overrides=["defects.p_bend=0.5"])  # many non-insertable tasks
    # Any feasible pose lies within delta of every hole centre e - d_k, so a window of
    # ±delta about the first one holds them all.
    window = np.stack(np.meshgrid(*(2 * [np.arange(-0.2, 0.2001, 0.004) * MM]), indexing="ij"), axis=-1).reshape(-1, 2)
    tasks = SampleTasks(heavy, 80, seed=3)
    found = [
        bool(np.any(feasible_offsets(t.pin_offsets_m, t.board_error_m, t.board_error_m - t.pin_offsets_m[0] + window, delta_m)))
        for t in tasks
    ]
    claimed = [t.insertable(delta_m) for t in tasks]
    assert 10 <= sum(claimed) <= 70  # both classes are exercised
    # A 4 µm grid can miss feasible sets smaller than the grid cell, never invent one.
    assert all(c or not f for c, f in zip(claimed, found))
    assert sum(c and not f for c, f in zip(claimed, found)) <= 2


def test_sampled_tasks_follow_the_scenario_models(scenario):
    tasks = SampleTasks(scenario, 2000, seed=0)
    errors = np.array([t.board_error_m for t in tasks])
    bent = np.array([np.linalg.norm(t.pin_offsets_m, axis=1) > 0 for t in tasks])
    np.testing.assert_allclose(errors.std(axis=0), [0.1 * MM, 0.1 * MM], rtol=0.06)
    assert abs(bent.mean() - 1 / 8) < 0.01
    assert np.max(np.linalg.norm(np.array([t.pin_offsets_m for t in tasks]), axis=-1)) <= 0.3 * MM
    again = SampleTasks(scenario, 5, seed=0)
    np.testing.assert_array_equal(again[4].pin_offsets_m, tasks[4].pin_offsets_m)


def test_run_task_counts_attempts_and_times_every_proposal(delta_m):
    task = Task(np.zeros((8, 2)), np.array([0.5 * MM, 0.0]))  # 0.5 mm off: spiral needs a while
    result = RunTask(SpiralPolicy(delta_m), task, delta_m, max_trials=20)
    assert result.success and not result.gave_up
    assert 2 <= result.attempts <= 20
    assert len(result.t_comp_s) == result.attempts
    far = Task(np.zeros((8, 2)), np.array([5 * MM, 0.0]))
    capped = RunTask(SpiralPolicy(delta_m), far, delta_m, max_trials=7)
    assert (capped.success, capped.attempts, capped.gave_up, len(capped.t_comp_s)) == (False, 7, False, 7)


# --- PIM -------------------------------------------------------------------------------


def test_fast_feasibility_is_the_components_definition(scenario):
    posterior = TolerancePosterior.FromConfig(PimConfig(num_samples=300), scenario.component, scenario.board, scenario.defects)
    rng = np.random.default_rng(5)
    posterior.reset(rng)
    xy = rng.normal(0.0, 0.2 * MM, (40, 2))
    expected = feasible_offsets(posterior.tip_offsets_m[None], np.zeros(2), xy[:, None], posterior.model.delta_m)
    got = posterior.model.feasible(xy, posterior.tip_offsets_m)
    np.testing.assert_array_equal(got, expected)
    assert 0.05 < got.mean() < 0.9  # a mix of feasible and infeasible pairs was compared


def test_resample_move_refill_matches_exact_rejection(scenario):
    # Refill only by MCMC moves (no rejection budget) after 7 failures around the nominal
    # pose, and compare with the exact posterior: 400k prior draws filtered by the history.
    failed = np.array([[0, 0], [0.25, 0], [-0.25, 0], [0, 0.25], [0, -0.25], [0.2, 0.2], [-0.2, -0.2]]) * MM
    probes = np.array([[0.2, -0.2], [-0.2, 0.2], [0.45, 0.0], [0.0, -0.45], [0.1, 0.1]]) * MM
    cfg = PimConfig(num_samples=3000, rejection_budget_per_sample=0.0, num_move_sweeps=20)
    posterior = TolerancePosterior.FromConfig(cfg, scenario.component, scenario.board, scenario.defects)
    rng = np.random.default_rng(0)
    posterior.reset(rng)
    for xy in failed:
        posterior.condition(xy[None], rng)
    e, d = posterior.model.sample(400_000, np.random.default_rng(1))
    c = tip_offsets(e, d)
    keep = posterior.model.consistent(c, failed)
    exact_p = posterior.model.feasible(probes, c[keep]).mean(axis=1)
    np.testing.assert_allclose(posterior.success_probability(probes), exact_p, atol=0.015)
    # The board-error spread is where a wrong Metropolis ratio shows (without the prior
    # ratio it comes out 0.63 mm instead of 0.37 mm).
    np.testing.assert_allclose(posterior.board_error_m.std(axis=0), e[keep].std(axis=0), rtol=0.06)
    bent = lambda pins: np.mean(np.sum(np.linalg.norm(pins, axis=-1) > 0, axis=-1))  # noqa: E731
    assert bent(posterior.pin_offsets_m) == pytest.approx(bent(d[keep]), abs=0.06)


def test_a_failed_pose_gets_probability_zero_and_the_next_proposal_moves_away(scenario, delta_m):
    pim = PimPolicy(PimConfig(), scenario.component, scenario.board, scenario.defects)
    pim.reset(11)
    first = pim.propose()
    assert first.success_probability > 0.1 and not first.uninsertable
    assert np.linalg.norm(first.xy_m) < 0.1 * MM  # with no failure the best pose is near nominal
    assert first.success_probability == pytest.approx(float(pim.success_probability(first.xy_m)))
    pim.report_failure(first.xy_m)
    assert float(pim.success_probability(first.xy_m)) == 0.0
    second = pim.propose()
    assert np.linalg.norm(second.xy_m - first.xy_m) > 0.25 * delta_m
    assert second.success_probability > 0.0
    assert np.all(pim.posterior.model.consistent(pim.posterior.tip_offsets_m, first.xy_m[None]))


def test_before_any_failure_pim_tries_the_perceived_pose(scenario):
    # The estimated P is flat near the nominal pose; its sampled argmax is not
    # significantly better, so PIM keeps the nominal pose (paper: x* first).
    pim = PimPolicy(PimConfig(), scenario.component, scenario.board, scenario.defects)
    nominal = 0
    for seed in range(40):
        pim.reset(seed)
        nominal += bool(np.all(pim.propose().xy_m == 0.0))
    assert nominal >= 37


def test_with_a_perfect_socket_and_camera_every_policy_succeeds_first_time(delta_m):
    s = perfect_scenario()
    cfg = PimConfig(**PAPER_LEARNED_PIM)
    policies = [MakePolicy(name, s, cfg) for name in ("pim", "random", "spiral")]
    policies.append(GreedyReferencePolicy(cfg, s.component, s.board, s.defects, num_samples=2000))
    for task in SampleTasks(s, 5, seed=1):
        for policy in policies:
            result = RunTask(policy, task, delta_m, seed=7)
            assert (result.success, result.attempts) == (True, 1), type(policy).__name__


def test_pim_gives_up_on_a_socket_that_cannot_fit(scenario, delta_m):
    pins = np.zeros((8, 2))
    pins[0], pins[7] = [0.3 * MM, 0.0], [-0.3 * MM, 0.0]  # tips 0.6 mm apart > 2 delta
    task = Task(pins, np.array([0.03 * MM, -0.05 * MM]))
    assert not task.insertable(delta_m)
    # The camera's Sigma and a give-up threshold of 6 %: the estimated success probability
    # of the best pose decays as the failures rule out the explanations of the misses.
    cfg = PimConfig(
        **PAPER_LEARNED_PIM,
        sigma_x_m=0.1 * MM,
        sigma_y_m=0.1 * MM,
        uninsertable_probability_threshold=0.06,
        feedback="binary",  # the pass/fail give-up rule (contact: tests/test_contact_pim.py)
    )
    pim = MakePolicy("pim", scenario, cfg)
    result = RunTask(pim, task, delta_m, seed=2)
    assert result.gave_up and not result.success
    assert 3 <= result.attempts < 20
    # The same policy does not give up on an easy socket that is 0.25 mm off.
    easy = RunTask(pim, Task(np.zeros((8, 2)), np.array([0.25 * MM, 0.0])), delta_m, seed=2)
    assert easy.success and not easy.gave_up


def test_an_unexplainable_history_is_reported_not_hidden(scenario):
    # PIM believes the socket is perfect and the camera nearly exact: every sample fits at
    # the nominal pose, so a failure there has no explanation.
    pim = PimPolicy(
        PimConfig(**PAPER_LEARNED_PIM, sigma_x_m=1e-6, sigma_y_m=1e-6),
        scenario.component,
        scenario.board,
        DefectModel(p_bend=0.0),
    )
    pim.reset(0)
    assert not pim.history_unexplained
    pim.report_failure(np.zeros(2))
    proposal = pim.propose()
    assert pim.history_unexplained
    assert proposal.uninsertable and proposal.success_probability == 0.0
    assert float(pim.success_probability(np.array([1e-6, 0.0]))) == 0.0


def test_same_seed_same_proposals(scenario):
    def sequence(policy, seed):
        policy.reset(seed)
        out = []
        for _ in range(4):
            p = policy.propose()
            out.append(p.xy_m)
            policy.report_failure(p.xy_m)
        return np.array(out)

    pim = small_pim(scenario)
    a, b, c = sequence(pim, 3), sequence(pim, 3), sequence(pim, 4)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-5  # another seed gives another search
    rnd = RandomPolicy(0.1 * MM, 0.1 * MM)
    np.testing.assert_array_equal(sequence(rnd, 9), sequence(rnd, 9))


@settings(max_examples=25, deadline=None)
@given(
    failures_mm=st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)), min_size=0, max_size=6),
    probes_mm=st.lists(st.tuples(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8)), min_size=1, max_size=5),
    seed=st.integers(0, 2**31),
)
def test_probabilities_are_probabilities_and_zero_at_every_failed_pose(scenario, failures_mm, probes_mm, seed):
    pim = small_pim(scenario)
    pim.reset(seed)
    failed = np.array(failures_mm, dtype=float).reshape(-1, 2) * MM
    for xy in failed:
        pim.report_failure(xy)
    proposal = pim.propose()
    p_probe = pim.success_probability(np.array(probes_mm) * MM)
    assert np.all((p_probe >= 0.0) & (p_probe <= 1.0))
    assert 0.0 <= proposal.success_probability <= 1.0
    np.testing.assert_array_equal(pim.success_probability(failed), np.zeros(len(failed)))
    posterior = pim.posterior
    assert len(posterior.board_error_m) == 120  # the set is refilled after every failure
    assert np.all(posterior.model.consistent(posterior.tip_offsets_m, failed))
    if not proposal.uninsertable:
        assert proposal.success_probability == pytest.approx(float(pim.success_probability(proposal.xy_m)))


# --- baselines -------------------------------------------------------------------------


def test_random_starts_at_nominal_then_samples_sigma(delta_m):
    policy = RandomPolicy(0.1 * MM, 0.3 * MM)
    policy.reset(0)
    first = policy.propose()
    np.testing.assert_array_equal(first.xy_m, [0.0, 0.0])
    assert math.isnan(first.success_probability) and not first.uninsertable
    xy = np.array([policy.propose().xy_m for _ in range(3000)])
    np.testing.assert_allclose(xy.std(axis=0), [0.1 * MM, 0.3 * MM], rtol=0.06)
    np.testing.assert_allclose(xy.mean(axis=0), [0.0, 0.0], atol=0.02 * MM)


def test_spiral_steps_about_delta_and_covers_the_disc(delta_m):
    spiral = SpiralPolicy(delta_m)
    spiral.reset(0)
    points = np.array([spiral.propose().xy_m for _ in range(30)])
    np.testing.assert_array_equal(points[0], [0.0, 0.0])
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert np.all(steps[1:] >= 0.88 * delta_m) and np.all(steps <= delta_m * (1 + 1e-9))
    radius = np.linalg.norm(points, axis=1)
    assert np.all(np.diff(radius) > 0)  # always outward
    # Every pose inside the covered disc is within ~delta/sqrt(2) of a tried one.
    grid = np.stack(np.meshgrid(*(2 * [np.linspace(-0.6, 0.6, 121) * MM])), axis=-1).reshape(-1, 2)
    inner = grid[np.linalg.norm(grid, axis=1) < radius[-1] - 0.5 * delta_m]
    gaps = np.min(np.linalg.norm(inner[:, None] - points[None], axis=-1), axis=1)
    assert gaps.max() < 0.75 * delta_m


# --- the benchmark ---------------------------------------------------------------------


@pytest.mark.slow
def test_pim_needs_fewer_attempts_than_random_on_the_same_tasks(scenario):
    # PIM's assumed Sigma set to the benchmark's camera sigma (0.1 mm, as in the paper cell);
    # with the Table I default Sigma = 0.3 mm PIM is no better than random (docs/PIM.md).
    # Measured at the paper's learned search parameters, 200 tasks, seeds 1-8: random minus
    # PIM mean_attempts_capped = 1.37 ± 0.35 (std over seeds, smallest 0.74; 1.51 at seed 0);
    # a PIM that ignored its failures would score like random. The margin 0.4 is 2.8 std
    # below the mean.
    cfg = PimConfig(**PAPER_LEARNED_PIM, sigma_x_m=0.1 * MM, sigma_y_m=0.1 * MM, feedback="binary")
    r = RunPimBench(scenario, ["pim", "random"], 200, seed=0, pim_config=cfg, progress=False)
    assert r["pim"]["insertable_tasks"] == r["random"]["insertable_tasks"] >= 190
    assert r["pim"]["mean_attempts_capped"] < r["random"]["mean_attempts_capped"] - 0.4
    assert r["pim"]["success_rate"] >= r["random"]["success_rate"]


def test_bench_metrics_are_consistent(scenario):
    r = RunPimBench(scenario, ["spiral", "random"], 60, seed=5, progress=False)
    for m in r.values():
        assert 0.0 <= m["success_rate"] <= 1.0
        assert m["uninsertable_given_up_rate"] == 0.0 or math.isnan(m["uninsertable_given_up_rate"])
        assert m["false_give_up_rate"] == 0.0  # the baselines never give up
        assert 1.0 <= m["mean_attempts_success"] <= m["mean_attempts_capped"] <= 21.0
        assert 0.0 <= m["t_comp_median_s"] <= m["t_comp_p95_s"]
        within = m["success_within_attempts"]  # fraction of insertable tasks inserted by attempt k
        assert len(within) == 20 and np.all(np.diff(within) >= 0.0)
        assert within[-1] == pytest.approx(m["success_rate"])
    assert r["spiral"]["insertable_tasks"] == r["random"]["insertable_tasks"]
    with pytest.raises(ValueError, match="unknown name 'bogus'"):
        MakePolicy("bogus", scenario, PimConfig())


def test_config_rejects_impossible_values():
    with pytest.raises(ValueError, match="num_samples"):
        PimConfig(num_samples=0)
    with pytest.raises(ValueError, match="threshold"):
        PimConfig(uninsertable_probability_threshold=1.5)


@pytest.mark.parametrize("popsize, num_elite, dim", [(50, 15, 2), (44, 15, 2), (20, 15, 3), (6, 1, 2)])
def test_fast_cmaes_is_purecma_bit_for_bit(popsize, num_elite, dim):
    """PIM's CMA-ES (_FastCmaes: batched normals, the zero weights dropped) proposes exactly
    purecma's populations, on an objective with plateaus (as PIM's), until both stop."""
    from cma import purecma

    from drake_insert.systems.pim.search import _EliteCmaParameters, _FastCmaes

    centre = np.linspace(-1.5, 1.0, dim)

    def objective(x):
        return list(-np.round(np.exp(-np.sum((np.asarray(x) - centre) ** 2, axis=1)), 2))

    reference_params = _EliteCmaParameters(popsize, num_elite, dim)
    reference_params.weights = (purecma.CMAESParameters(dim, 2 * num_elite).weights + [0.0] * popsize)[:popsize]
    rng_ref, rng_fast = np.random.default_rng(3), np.random.default_rng(3)
    reference = purecma.CMAES([0.0] * dim, 1.0, popsize=popsize, randn=lambda m, s: m + s * rng_ref.standard_normal())
    reference.params = reference_params
    fast = _FastCmaes(_EliteCmaParameters(popsize, num_elite, dim), rng_fast)
    for _ in range(30):
        x_ref, x_fast = np.array(reference.ask()), fast.ask()
        assert np.array_equal(x_ref, x_fast)
        reference.tell(x_ref.tolist(), objective(x_ref))
        fast.tell(x_fast, objective(x_fast))
        assert reference.sigma == fast.sigma and reference.xmean == fast.xmean
        assert bool(reference.stop()) == bool(fast.stop())
        if reference.stop():
            break
    assert rng_ref.random() == rng_fast.random()  # the same draws consumed
