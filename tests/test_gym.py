"""The Gymnasium environments: API conformance, reproducibility, bad actions, eq. (6)'s
rewards on known tasks, the baselines through Attempt-v0 against pim-bench, and
Insert-v0 reproducing RunEpisode with PIM as the agent."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import drake_insert.gym
import drake_insert.gym.attempt
from drake_insert.episode.run import RunEpisode
from drake_insert.episode.tasks import Task
from drake_insert.experiments.pim_bench import RunPimBench
from drake_insert.gym.agents import PolicyAgent, RunBenchmarkThroughEnv
from drake_insert.gym.attempt import AttemptEnv
from drake_insert.scenario import FAST_SCENARIO, LoadScenario
from drake_insert.systems.mcap_log import SummarizeLog
from drake_insert.systems.pim.factory import MakePolicy

DELTA_M = 0.0002  # the paper part's radial tolerance
N_PINS = 8


def _Act(x_m=0.0, y_m=0.0, give_up=0):
    return {"offset_m": np.array([x_m, y_m]), "give_up": give_up}


def test_attempt_env_passes_gymnasiums_checker():
    check_env(gym.make(drake_insert.gym.ATTEMPT_ID).unwrapped)


def test_a_seed_reproduces_the_task_and_the_episode():
    def Episode(seed):
        env = gym.make(drake_insert.gym.ATTEMPT_ID)
        observation, _ = env.reset(seed=seed)
        rng, trace = np.random.default_rng(0), []
        for _ in range(5):
            observation, reward, terminated, _, _ = env.step(_Act(*rng.normal(0.0, 1e-4, 2)))
            trace.append((observation["failed_offsets_m"].copy(), reward, terminated))
            if terminated:
                break
        return env.unwrapped.task, trace

    (task_a, trace_a), (task_b, trace_b), (task_c, _) = Episode(7), Episode(7), Episode(8)
    np.testing.assert_array_equal(task_a.board_error_m, task_b.board_error_m)
    np.testing.assert_array_equal(task_a.pin_offsets_m, task_b.pin_offsets_m)
    assert len(trace_a) == len(trace_b)
    for (obs_a, r_a, t_a), (obs_b, r_b, t_b) in zip(trace_a, trace_b, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert (r_a, t_a) == (r_b, t_b)
    assert not np.array_equal(task_a.board_error_m, task_c.board_error_m)


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (_Act(np.nan, 0.0), r"action.offset_m: \[nan, 0.0\]: expected finite numbers in \[-0.002, 0.002\] m"),
        (_Act(0.003, 0.0), r"action.offset_m: \[0.003, 0.0\]: expected finite numbers"),
        ({"offset_m": [0.0, 0.0, 0.0], "give_up": 0}, r"action.offset_m: \[0.0, 0.0, 0.0\]: expected 2 numbers"),
        (_Act(give_up=2), r"action.give_up: 2: expected 0 or 1"),
        (np.zeros(3), r"action: .*expected a dict with keys offset_m"),
    ],
)
def test_a_bad_action_is_a_one_line_error(action, message):
    env = AttemptEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    env.step(_Act())  # the episode goes on: nothing was attempted


def _Clean(pin_offsets_m=None, board_error_m=(0.0, 0.0)):
    offsets = np.zeros((N_PINS, 2)) if pin_offsets_m is None else np.asarray(pin_offsets_m, float)
    return Task(offsets, np.asarray(board_error_m, float))


def test_rewards_are_eq6s_terms_per_step():
    env = AttemptEnv()
    # The board 0.3 mm off in x: the nominal pose fails (-2), the true one inserts (-2).
    env.reset(options={"task": _Clean(board_error_m=(0.0003, 0.0))})
    observation, reward, terminated, _, info = env.step(_Act())
    assert (reward, terminated, info["success"]) == (-2.0, False, False)
    assert observation["failed_mask"].tolist() == [1] + [0] * 19 and observation["tolerance_m"][0] == pytest.approx(DELTA_M)
    _, reward, terminated, _, info = env.step(_Act(0.0003, 0.0))
    assert (reward, terminated, info["success"], info["attempts"]) == (-2.0, True, True, 2)
    # Giving up on an insertable task costs the failure penalty; on an uninsertable one nothing.
    env.reset(options={"task": _Clean()})
    assert env.step(_Act(give_up=1))[1:3] == (-100.0, True)
    bent = np.zeros((N_PINS, 2))
    bent[0], bent[1] = [0.00025, 0.0], [-0.00025, 0.0]  # 0.5 mm apart > 2 delta
    env.reset(options={"task": _Clean(bent)})
    assert env.step(_Act(give_up=1))[1:3] == (0.0, True)
    # Twenty failed attempts: -2 each and -100 for failing.
    env.reset(options={"task": _Clean(bent)})
    rewards = [env.step(_Act())[1] for _ in range(20)]
    assert rewards == [-2.0] * 19 + [-102.0]
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(_Act())


NOISELESS = ["pim.contact.force_noise_N=0", "pim.contact.torque_noise_Nm=0"]


def test_a_failure_is_observed_with_its_wrench_and_centre_of_pressure():
    """The geometric simulator's contact observation: the contact force on the touching
    tips, their load-weighted centre of pressure, masked alike with the failure rows."""
    env = AttemptEnv(overrides=NOISELESS)
    force_N = env.scenario.pim.contact.contact_force_N
    pins_m = env.scenario.component.nominal_pin_xy_m()
    # One pin bent 0.3 mm in +x, the others straight and the board where it was seen: at
    # the nominal pose only that pin lands on the board, so the CoP is its tip.
    bent = np.zeros((N_PINS, 2))
    bent[2] = [0.0003, 0.0]
    env.reset(options={"task": _Clean(bent)})
    observation, *_ = env.step(_Act())
    assert observation["contact_mask"].tolist() == observation["failed_mask"].tolist() == [1] + [0] * 19
    np.testing.assert_allclose(observation["contact_cop_m"][0], pins_m[2] + bent[2], atol=1e-12)
    assert observation["contact_normal_force_N"][0] == pytest.approx(force_N)
    np.testing.assert_allclose(observation["contact_wrench_G"][0, :3], [0.0, 0.0, -force_N], atol=1e-12)  # z_G is down
    contact = env.scenario.pim.contact  # the readings of the averaging window at the sensor's rate
    assert observation["contact_readings"][0] == round(contact.window_s * contact.sensor_rate_hz) > 10
    # The board 0.3 mm off: every pin touches, the CoP is inside the pin grid and the second
    # failure fills the second row.
    env.reset(options={"task": _Clean(board_error_m=(0.0003, 0.0))})
    env.step(_Act())
    observation, *_ = env.step(_Act(-0.0003, 0.0))
    assert observation["contact_mask"].tolist()[:3] == [1, 1, 0]
    for k in range(2):
        cop = observation["contact_cop_m"][k]
        assert np.all(cop >= pins_m.min(axis=0) - 1e-9) and np.all(cop <= pins_m.max(axis=0) + 1e-9)
        assert observation["contact_normal_force_N"][k] == pytest.approx(force_N)
    # With the sensor's noise the same seed gives the same wrenches, another seed others.
    noisy = AttemptEnv()
    wrenches = []
    for seed in (4, 4, 5):
        noisy.reset(seed=seed, options={"task": _Clean(bent)})
        wrenches.append(noisy.step(_Act())[0]["contact_wrench_G"][0])
    np.testing.assert_array_equal(wrenches[0], wrenches[1])
    assert not np.array_equal(wrenches[0], wrenches[2])
    assert np.abs(wrenches[0][2] + force_N) < 0.1  # the averaged noise: 1/16 N / sqrt(readings) per axis


def test_the_vector_envs_wrenches_are_the_simulators():
    """AttemptVectorEnv's batched wrench and CoP are contact_observation's, row by row."""
    from drake_insert.cell.contact_observation import CentreOfPressure, SimulateWrench, WindowReadings
    from drake_insert.gym.attempt import CentresOfPressure, SimulateWrenches

    scenario = LoadScenario(overrides=NOISELESS)
    model = drake_insert.gym.attempt.TaskWrenchModel.FromComponent(
        scenario.pim.contact, scenario.component, np.full(N_PINS, DELTA_M)
    )
    rng = np.random.default_rng(0)
    offsets = rng.normal(0.0, 0.0002, (6, N_PINS, 2))
    errors = rng.normal(0.0, 0.0003, (6, 2))
    xy = np.full((6, 2), 0.0004)  # 0.4 mm off: a failure for every task
    got = SimulateWrenches(model, offsets, offsets - errors[:, None, :], xy, rng)
    cops, fzs = CentresOfPressure(got, model.lever_arm_m)
    pegged = dataclasses.replace(model, tip_height_m=np.array([0.001] + [0.0] * (N_PINS - 1)))  # pin 0 a shorter peg
    np.testing.assert_allclose(
        SimulateWrenches(pegged, offsets, offsets - errors[:, None, :], xy, np.random.default_rng(1)),
        [
            SimulateWrench(
                c,
                model.nominal_pin_xy_m,
                o,
                e,
                p,
                model.delta_m,
                model.lever_arm_m,
                np.random.default_rng(1),
                pegged.tip_height_m,
            )
            for c, o, e, p in zip([model.config] * 6, offsets, errors, xy, strict=True)
        ],
        atol=1e-9,
    )
    for i in range(6):
        want = SimulateWrench(
            model.config, model.nominal_pin_xy_m, offsets[i], errors[i], xy[i], model.delta_m, model.lever_arm_m, rng
        )
        np.testing.assert_allclose(got[i], want, atol=1e-12)
        cop, fz = CentreOfPressure(want, model.lever_arm_m)
        np.testing.assert_allclose(cops[i], cop, atol=1e-12)
        assert fzs[i] == pytest.approx(fz)
    envs = gym.make_vec(drake_insert.gym.ATTEMPT_ID, num_envs=3, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    observations, *_ = envs.step({"offset_m": np.full((3, 2), 0.0015), "give_up": np.zeros(3, dtype=np.int64)})
    assert (
        observations["contact_mask"][:, 0].tolist() == [1, 1, 1]
        and observations["contact_readings"][:, 0].tolist() == [WindowReadings(scenario.pim.contact)] * 3
    )
    assert np.all(np.abs(observations["contact_normal_force_N"][:, 0] - scenario.pim.contact.contact_force_N) < 0.1)


def test_options_change_the_part_and_the_regime():
    env = AttemptEnv()
    observation, _ = env.reset(seed=1, options={"overrides": ["board.hole_diameter_m=0.0012", "defects.p_bend=1.0"]})
    assert observation["tolerance_m"][0] == pytest.approx(0.0003)
    assert np.all(np.linalg.norm(env.task.pin_offsets_m, axis=1) > 0)  # every pin bent
    observation, _ = env.reset(seed=1)
    assert observation["tolerance_m"][0] == pytest.approx(DELTA_M)


@pytest.mark.parametrize("mode", ["sync", "async", "vector_entry_point"])
def test_make_vec_steps_tasks_and_resets_them(mode):
    envs = gym.make_vec(drake_insert.gym.ATTEMPT_ID, num_envs=4, vectorization_mode=mode)
    observations, _ = envs.reset(seed=3)
    assert observations["failed_offsets_m"].shape == (4, 20, 2)
    rng, ended, returns = np.random.default_rng(0), 0, []
    total = np.zeros(4)
    for _ in range(120):
        offsets = rng.normal(0.0, 1e-4, (4, 2))
        observations, rewards, terminated, truncated, _ = envs.step({"offset_m": offsets, "give_up": np.zeros(4, dtype=np.int64)})
        total += rewards
        for i in np.flatnonzero(terminated):
            returns.append(total[i])
            total[i] = 0.0
        ended += int(terminated.sum())
        assert not truncated.any()
    envs.close()
    assert ended >= 4
    # Every return is -2 L, or -140 for twenty failures.
    assert all(r == -140.0 or (r % 2 == 0 and -40.0 <= r <= -2.0) for r in returns)


def test_the_numpy_vector_env_agrees_with_the_single_env_on_the_same_task():
    overrides = ["instance.perception_error_m=[0.0003, 0.0]", "instance.sample_defects=false"]
    envs = gym.make_vec(drake_insert.gym.ATTEMPT_ID, num_envs=2, vectorization_mode="vector_entry_point", overrides=overrides)
    single = AttemptEnv(overrides=overrides)
    envs.reset(seed=0)
    single.reset(seed=0)
    for x_m in (0.0, 0.0001, -0.0003):
        _, rewards, terminated, _, _ = envs.step({"offset_m": np.array([[x_m, 0.0]] * 2), "give_up": np.zeros(2, dtype=np.int64)})
        _, reward, done, _, _ = single.step(_Act(x_m, 0.0))
        assert rewards.tolist() == [reward] * 2 and terminated.tolist() == [done] * 2
    assert done  # the third offset is the true pose
    with pytest.raises(ValueError, match=r"actions.offset_m\[1\]: \[nan, 0.0\]"):
        envs.step({"offset_m": np.array([[0.0, 0.0], [np.nan, 0.0]]), "give_up": np.zeros(2, dtype=np.int64)})


def test_the_numpy_vector_env_reproduces_its_tasks_from_a_seed():
    def Run(seed):
        envs = drake_insert.gym.attempt.AttemptVectorEnv(num_envs=8)
        observations, _ = envs.reset(seed=seed)
        trace = []
        for _ in range(6):
            offsets = np.full((8, 2), 1e-4)
            observations, rewards, terminated, _, _ = envs.step({"offset_m": offsets, "give_up": np.zeros(8, dtype=np.int64)})
            trace.append((rewards.tolist(), terminated.tolist(), observations["failed_mask"].sum(axis=1).tolist()))
        return trace

    assert Run(5) == Run(5)
    assert Run(5) != Run(6)


def _Metrics(rows, insertable):
    ok = np.array([r["success"] for r in rows])
    gave_up = np.array([r["gave_up"] for r in rows])
    attempts = np.array([r["attempts"] for r in rows], float)
    returns = np.array([r["return"] for r in rows])
    mean = lambda v: float(np.mean(v)) if len(v) else float("nan")  # noqa: E731
    return {
        "success_rate": mean(ok[insertable]),
        "mean_attempts_success": mean(attempts[ok]),
        "false_give_up_rate": mean(gave_up[insertable]),
        "uninsertable_given_up_rate": mean(gave_up[~insertable]),
        "mean_return_insertable": mean(returns[insertable]),
    }


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "feedback", "num_tasks"),
    [
        ("pim", "contact", 50),
        ("pim", "binary", 50),
        ("random", "contact", 50),
        ("spiral", "contact", 50),
        ("greedy", "binary", 4),
    ],
)
def test_the_baselines_through_the_env_give_pim_benchs_numbers(name, feedback, num_tasks):
    """The same tasks, policy seeds and simulated wrenches as pim-bench (greedy, the slow
    reference at ~2 s a task, on 4 of them); PIM with contact feedback conditions on the
    observation's wrenches, with binary feedback on pass/fail alone. Eq. (6) without
    t_comp: the environment does not time the agent."""
    scenario = LoadScenario(overrides=[f"pim.feedback={feedback}"])
    bench = RunPimBench(scenario, [name], num_tasks, 0, scenario.pim, progress=False)[name]
    env = gym.make(drake_insert.gym.ATTEMPT_ID, scenario=scenario)
    rows = RunBenchmarkThroughEnv(env, MakePolicy(name, scenario, scenario.pim), scenario, num_tasks, 0)
    from drake_insert.episode.tasks import SampleTasks

    insertable = np.array([t.insertable(DELTA_M) for t in SampleTasks(scenario, num_tasks, 0)])
    got = _Metrics(rows, insertable)
    for key in ("success_rate", "mean_attempts_success", "false_give_up_rate", "uninsertable_given_up_rate"):
        assert got[key] == pytest.approx(bench[key], nan_ok=True), key
    assert got["mean_return_insertable"] == pytest.approx(bench["mean_reward_eq6"] + bench["t_comp_per_task_s"], abs=1e-9)
    assert bench["num_tasks"] == len(rows) and 0.0 < got["success_rate"] <= 1.0


@pytest.mark.slow
def test_insert_env_with_pim_as_the_agent_is_run_episode(tmp_path):
    """The agent acts where PIM acts: PIM driven through the environment gives the episode
    RunEpisode simulates with PIM inside, to the bit."""
    # Contact PIM on both sides: the agent's observation carries SIA's averaged wrenches.
    scenario = LoadScenario(FAST_SCENARIO)
    assert scenario.pim.feedback == "contact"
    reference = RunEpisode(scenario, seed=3).report
    env = gym.make(drake_insert.gym.INSERT_ID)
    agent = PolicyAgent(MakePolicy("pim", scenario, scenario.pim))
    observation, info = env.reset(options={"episode_seed": 3, "log_path": tmp_path / "insert.mcap"})
    agent.reset(3)
    rewards, done = [], False
    while not done:
        observation, reward, terminated, truncated, info = env.step(agent.act(observation))
        rewards.append(reward)
        done = terminated or truncated
    report = info["report"]
    assert terminated and not truncated
    assert len(rewards) == reference["attempts"] and rewards[:-1] == [0.0] * (len(rewards) - 1)
    assert rewards[-1] == reference["reward"]
    for key in ("success", "attempts", "collisions", "max_contact_force_N", "sim_time_s", "attempted_xy_m", "timeline"):
        assert report[key] == reference[key], key
    assert int(observation["failed_mask"].sum()) == reference["attempts"] - 1
    np.testing.assert_allclose(observation["failed_offsets_m"][: reference["attempts"] - 1], reference["attempted_xy_m"][:-1])
    contacts = observation["contact_mask"].astype(bool)
    assert contacts.any() and np.all(contacts <= observation["failed_mask"].astype(bool))
    assert np.all(observation["contact_normal_force_N"][contacts] > 0.5)  # the pins pressed on the board
    summary = SummarizeLog(tmp_path / "insert.mcap")  # the episode's log, closed with its report
    assert summary["complete"] and summary["peak_contact_force_N"] == reference["max_contact_force_N"]


@pytest.mark.slow
def test_insert_env_passes_the_checker_and_refuses_bad_actions():
    env = gym.make(drake_insert.gym.INSERT_ID).unwrapped
    check_env(env, skip_render_check=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action.offset_m: \[nan, 0.0\]"):
        env.step(_Act(np.nan, 0.0))
    # The same seed, the same action: the same first failure (an offset 0.6 mm off collides).
    firsts = []
    for _ in range(2):
        _, info = env.reset(seed=11)
        observation, reward, terminated, _, step_info = env.step(_Act(0.0006, 0.0))
        firsts.append(
            (info["episode_seed"], observation["failed_offsets_m"][0].tolist(), reward, terminated, step_info["sim_time_s"])
        )
    assert firsts[0] == firsts[1] and firsts[0][1] == [0.0006, 0.0] and not firsts[0][3]
    env.reset(seed=0)
    # A give-up ends the episode at once (no attempt): eq. (5) with the failure penalty.
    _, reward, terminated, _, info = env.step(_Act(give_up=1))
    assert terminated and info["report"]["reason"] == "uninsertable" and info["report"]["attempts"] == 0
    assert reward == info["report"]["reward"] <= -100.0


def test_the_flat_wrapper_for_sb3_maps_actions_and_observations():
    """SB3's spaces on Attempt-v0 (gym/sb3.py, no SB3 needed): a3 > 0 gives up, a[:2]
    scales to metres, the observation is the padded history with its contact rows."""
    from drake_insert.gym.sb3 import FlatAttemptEnv

    env = FlatAttemptEnv(AttemptEnv(overrides=NOISELESS), scale_m=0.001)
    check_env(env)
    flat, _ = env.reset(options={"task": _Clean(board_error_m=(0.0003, 0.0))})
    assert flat.shape == (121,) and not flat.any()
    flat, reward, terminated, _, info = env.step(np.array([-0.1, 0.0, -0.5], np.float32))  # 0.4 mm off: fails
    assert (reward, terminated, info["attempts"]) == (-0.02, False, 1)
    assert flat[0] == pytest.approx(-0.1) and flat[40] == 1.0  # offset / scale, then the mask
    assert flat[100] == pytest.approx(1.0) and flat[-1] == pytest.approx(1 / 20)  # F_n / the model's force, attempts / 20
    _, reward, terminated, _, info = env.step(np.array([0.3, 0.0, -0.5], np.float32))  # the true pose
    assert terminated and info["success"] and reward == pytest.approx(-0.02)
    env.reset(options={"task": _Clean()})
    _, reward, terminated, _, info = env.step(np.array([0.0, 0.0, 0.2], np.float32))  # a (false) give-up
    assert terminated and info["gave_up"] and reward == pytest.approx(-1.0)


@pytest.mark.slow
def test_a_trained_sb3_model_plays_pim_benchs_tasks(tmp_path):
    """A few PPO updates, saved and loaded as pim-bench's `sb3:PATH` policy: it plays the
    benchmark's tasks with the history the environment would have shown it."""
    pytest.importorskip("stable_baselines3")
    from drake_insert.gym.sb3 import Sb3Policy, TrainPpo

    scenario = LoadScenario()
    result = TrainPpo(scenario, tmp_path / "ppo.zip", budget_s=60.0, num_envs=2, max_steps=1024, log=lambda _: None)
    assert result["steps"] >= 1024 and (tmp_path / "ppo.zip").is_file()
    bench = RunPimBench(
        scenario, ["sb3"], 5, 0, scenario.pim, progress=False, factories={"sb3": lambda s: Sb3Policy(tmp_path / "ppo.zip", s)}
    )["sb3"]
    assert bench["num_tasks"] == 5 and 0.0 <= bench["success_rate"] <= 1.0
    # The policy saw pim-bench's failures as the environment's observation rows.
    policy = Sb3Policy(tmp_path / "ppo.zip", scenario)
    env = AttemptEnv()
    observation, _ = env.reset(seed=2)
    agent = PolicyAgent(policy)
    agent.reset(0)
    for _ in range(3):
        observation, _, terminated, _, _ = env.step(agent.act(observation))
        if terminated:
            break
    history = policy._history.observation()
    for key in ("failed_offsets_m", "failed_mask", "contact_wrench_G", "contact_cop_m"):
        np.testing.assert_allclose(history[key], observation[key], err_msg=key)


CLEAN_CELL = ["instance.sample_defects=false", "instance.sample_perception_error=false"]


@pytest.mark.slow
def test_insert_control_env_passes_the_checker_reproduces_and_refuses_bad_actions():
    from drake_insert.gym.control import InsertControlEnv

    env = gym.make(drake_insert.gym.INSERT_CONTROL_ID)
    assert env.spec.max_episode_steps == 200 and isinstance(env.unwrapped, InsertControlEnv)
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    for action, message in [
        (np.array([np.nan, 0.0, 0.0]), r"action: \[nan, 0.0, 0.0\]: expected finite numbers in \[-1, 1\]"),
        (np.array([0.0, 1.5, 0.0]), r"action: \[0.0, 1.5, 0.0\]: expected finite numbers"),
        (np.zeros(2), r"action: .*expected 3 numbers"),
        ({"offset_m": [0, 0]}, r"action: .*expected 3 numbers"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.step(action)

    # The same seed and actions: the same episode, step for step.
    def Trace(seed):
        observation, info = env.reset(seed=seed)
        trace = [observation]
        for _ in range(5):
            observation, reward, *_ = env.step(np.array([0.3, -0.2, -1.0]))
            trace.append(np.append(observation, reward))
        return info["episode_seed"], trace

    (seed_a, a), (seed_b, b), (seed_c, _) = Trace(4), Trace(4), Trace(5)
    assert seed_a == seed_b != seed_c
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    # Each step moved the goal by (0.3, -0.2, -1) mm from the start, 27.5 mm above x̂*.
    np.testing.assert_allclose(a[-1][3:6], [0.0015, -0.001, 0.0275 - 0.005], atol=1e-12)


@pytest.mark.slow
def test_straight_down_inserts_a_clean_part_and_a_misaligned_press_fails():
    """The physics decides: a part without defects or perception error inserts when the
    goal goes straight down (terminated, success, the pins below the board surface), and
    3 mm off the holes the pins press on the board until the 5 N limit (failure, -100)."""
    env = gym.make(drake_insert.gym.INSERT_CONTROL_ID, overrides=CLEAN_CELL)
    for dx, want in ((0.0, "success"), (1.0, "failure")):
        env.reset(seed=1)
        total, done, steps = 0.0, False, 0
        while not done:
            action = np.array([dx if steps < 3 else 0.0, 0.0, -1.0])  # 3 mm aside, then down
            observation, reward, terminated, truncated, info = env.step(action)
            total, steps, done = total + reward, steps + 1, terminated or truncated
        assert terminated and info["outcome"].startswith(want), info
        if want == "success":
            assert observation[2] <= 0.0002 and info["peak_force_N"] < 1.0  # at depth, no press
            assert total == pytest.approx(-info["sim_time_s"] - 0.1 * info["peak_force_N"], abs=1e-9)
        else:
            assert info["peak_force_N"] > 5.0 and observation[2] > 0.002  # stopped on the board surface
            assert total <= -100.0
