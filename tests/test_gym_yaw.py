"""The Gymnasium environments with a board yaw error: the yaw in the action and in the
observation of past attempts, a turned attempt judged by the turned pins and holes, bad
yaws refused in one line, the spaces without yaw unchanged, and PIM's (x, y, theta)
search through Attempt-v0 giving pim-bench's numbers on a long part."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import drake_insert.gym
from drake_insert.cell.parts import PartFootprint
from drake_insert.episode.tasks import SampleTasks, Task
from drake_insert.experiments.pim_bench import RunPimBench
from drake_insert.gym.agents import PolicyAgent, RunBenchmarkThroughEnv
from drake_insert.gym.attempt import AttemptEnv, AttemptVectorEnv
from drake_insert.gym.spaces import YAW_BOUND_SIGMAS
from drake_insert.scenario import LoadScenario
from drake_insert.systems.pim.factory import MakePolicy

MM = 1e-3
SIGMA_YAW_RAD = 0.006
DIP40 = [f"component.footprint={PartFootprint('dip40_socket')}", "defects.p_bend=0"]
YAW = [f"perception.sigma_yaw_rad={SIGMA_YAW_RAD}"]
# The board turned by 12 mrad and moved (0.05, -0.03) mm: the DIP-40's end holes are 0.30 mm
# off their pins (delta = 0.17 mm), so no offset (x, y) inserts; the turn by phi at e does.
PHI_RAD = 0.012
E_M = np.array([0.05 * MM, -0.03 * MM])


def _Act(x_m=0.0, y_m=0.0, yaw_rad=0.0, give_up=0):
    return {"offset_m": np.array([x_m, y_m]), "yaw_rad": np.array([yaw_rad]), "give_up": give_up}


def _Turned(env: AttemptEnv) -> Task:
    return Task(np.zeros((40, 2)), E_M.copy(), PHI_RAD, env.scenario.component.nominal_pin_xy_m())


def test_the_yaw_action_and_observation_and_the_spaces_without_yaw():
    flat = AttemptEnv()
    assert sorted(flat.action_space.spaces) == ["give_up", "offset_m"] and flat.max_yaw_rad == 0.0
    assert "failed_yaw_rad" not in flat.observation_space.spaces
    env = AttemptEnv(overrides=YAW)
    check_env(env)
    bound = env.action_space["yaw_rad"]
    assert bound.shape == (1,) and bound.high[0] == pytest.approx(YAW_BOUND_SIGMAS * SIGMA_YAW_RAD)
    assert env.observation_space["failed_yaw_rad"].shape == (20,)
    # The same spaces in the numpy vector environment, and gymnasium's checker on a wrapped one.
    vec = AttemptVectorEnv(num_envs=2, overrides=YAW)
    assert vec.single_action_space == env.action_space and vec.single_observation_space == env.observation_space
    check_env(AttemptEnv(overrides=[*DIP40, *YAW], max_yaw_rad=0.02))


def test_a_turned_attempt_inserts_a_yaw_error_no_offset_fits():
    env = AttemptEnv(overrides=[*DIP40, *YAW])
    delta_m = 0.17 * MM
    env.reset(options={"task": _Turned(env)})
    # The perceived pose: the end pins 0.30 mm off their holes; the failure keeps its yaw.
    observation, reward, terminated, _, info = env.step(_Act())
    assert (reward, terminated, info["success"]) == (-2.0, False, False)
    # A quarter of the turn: the end pins r (3/4) phi = 0.23 mm off, a failure at that yaw.
    observation, reward, terminated, _, info = env.step(_Act(*E_M, yaw_rad=0.25 * PHI_RAD))
    worst_m = np.max(np.linalg.norm(env.task.tip_errors_m(np.array([*E_M, 0.25 * PHI_RAD])), axis=1))
    assert not info["success"] and worst_m > delta_m
    assert worst_m == pytest.approx(0.75 * PHI_RAD * 25.30 * MM, rel=0.01)  # |p| = 25.30 mm at the corner pins
    assert observation["failed_yaw_rad"][:3].tolist() == [0.0, 0.25 * PHI_RAD, 0.0]
    assert observation["failed_offsets_m"][1].tolist() == E_M.tolist() and observation["contact_mask"][:2].tolist() == [1, 1]
    # The translation alone fails: the end pins are still r phi = 0.30 mm off.
    env.reset(options={"task": _Turned(env)})
    assert not env.step(_Act(*E_M))[-1]["success"]
    # The full turn about S's origin at the board's offset puts every pin on its hole: -2.
    _, reward, terminated, _, info = env.step(_Act(*E_M, yaw_rad=PHI_RAD))
    assert (reward, terminated, info["success"], info["attempts"]) == (-2.0, True, True, 2)
    # Giving up on it is a false give-up (some (x, y, theta) inserts), though no (x, y) does.
    assert not _Turned(env).insertable(delta_m)
    env.reset(options={"task": _Turned(env)})
    assert env.step(_Act(give_up=1))[1:3] == (-100.0, True)


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (_Act(yaw_rad=math.nan), r"action.yaw_rad: nan: expected a finite number in \[-0.06, 0.06\] rad"),
        (_Act(yaw_rad=0.07), r"action.yaw_rad: 0.07: expected a finite number"),
        ({"offset_m": [0.0, 0.0], "yaw_rad": [0.0, 0.0], "give_up": 0}, r"action.yaw_rad: \[0.0, 0.0\]: expected 1 number"),
        ({"offset_m": [0.0, 0.0], "give_up": 0}, r"action: .*expected a dict with keys offset_m .*, yaw_rad"),
    ],
)
def test_a_bad_yaw_is_a_one_line_error(action, message):
    env = AttemptEnv(overrides=YAW)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message) as error:
        env.step(action)
    assert "\n" not in str(error.value)
    env.step(_Act())  # nothing was attempted: the episode goes on


def test_an_environment_without_the_yaw_action_refuses_a_turned_task():
    env = AttemptEnv()
    with pytest.raises(ValueError, match=r"perception.sigma_yaw_rad: 0.006: expected 0 .*without the yaw action"):
        env.reset(options={"overrides": YAW})
    with pytest.raises(ValueError, match=r"options.task.board_yaw_rad: 0.012: expected 0"):
        env.reset(options={"task": _Turned(AttemptEnv(overrides=DIP40))})
    with pytest.raises(ValueError, match=r"max_yaw_rad: 0.01: expected .*above the scenario's board yaw error"):
        AttemptEnv(overrides=["instance.perception_yaw_error_rad=[0.02]"], max_yaw_rad=0.01)


def test_the_numpy_vector_env_agrees_with_the_single_env_on_a_turned_task():
    overrides = [
        *DIP40,
        *YAW,
        "instance.perception_error_m=[0.00005, -0.00003]",
        f"instance.perception_yaw_error_rad=[{-PHI_RAD}]",
    ]
    envs = gym.make_vec(drake_insert.gym.ATTEMPT_ID, num_envs=2, vectorization_mode="vector_entry_point", overrides=overrides)
    single = AttemptEnv(overrides=overrides)
    envs.reset(seed=0)
    single.reset(seed=0)
    phi = single.task.board_yaw_rad
    e = single.task.board_error_m
    assert phi == PHI_RAD
    for pose in ((0.0, 0.0, 0.0), (*e, 0.0), (*e, 0.25 * phi), (*e, phi)):
        actions = {
            "offset_m": np.array([pose[:2]] * 2),
            "yaw_rad": np.full((2, 1), pose[2]),
            "give_up": np.zeros(2, dtype=np.int64),
        }
        observations, rewards, terminated, _, _ = envs.step(actions)
        observation, reward, done, _, _ = single.step(_Act(*pose))
        assert rewards.tolist() == [reward] * 2 and terminated.tolist() == [done] * 2, pose
        np.testing.assert_array_equal(observations["failed_yaw_rad"][0], observation["failed_yaw_rad"])
    assert done  # the last pose is the true one
    with pytest.raises(ValueError, match=r"actions.yaw_rad\[1\]: nan: expected a finite number"):
        envs.step(
            {"offset_m": np.zeros((2, 2)), "yaw_rad": np.array([[0.0], [math.nan]]), "give_up": np.zeros(2, dtype=np.int64)}
        )


def test_policy_agent_refuses_a_turn_the_environment_cannot_make():
    class Turning:
        def reset(self, seed):
            pass

        def propose(self):
            from drake_insert.systems.pim.api import Proposal

            return Proposal(np.zeros(2), math.nan, False, yaw_rad=0.01)

        def report_failure(self, xy_m, wrench=None):
            pass

    observation, _ = AttemptEnv().reset(seed=0)
    with pytest.raises(ValueError, match=r"proposal.yaw_rad: 0.01: expected 0: the environment has no yaw action"):
        PolicyAgent(Turning()).act(observation)


@pytest.mark.slow
@pytest.mark.parametrize("feedback", ["binary", "contact"])
def test_pim_through_the_env_is_pim_bench_on_a_yaw_scenario(feedback):
    """PIM's (x, y, theta) search on DIP-40 tasks with a board yaw error (3 x the camera
    class's): the same tasks, seeds and wrenches through Attempt-v0 give pim-bench's
    success, attempts and give-ups, and its proposals turn the socket."""
    scenario = LoadScenario(
        overrides=[
            f"component.footprint={PartFootprint('dip40_socket')}",
            "defects.p_bend=0",
            "perception.sigma_yaw_rad=0.0084",
            "pim.sigma_yaw_rad=0.0084",
            f"pim.feedback={feedback}",
        ]
    )
    num_tasks = 4
    bench = RunPimBench(scenario, ["pim"], num_tasks, 0, scenario.pim, progress=False)["pim"]
    env = gym.make(drake_insert.gym.ATTEMPT_ID, scenario=scenario)
    rows = RunBenchmarkThroughEnv(env, MakePolicy("pim", scenario, scenario.pim), scenario, num_tasks, 0)
    delta_m = 0.17 * MM
    insertable = np.array([t.insertable(delta_m, turn=True) for t in SampleTasks(scenario, num_tasks, 0)])
    assert insertable.sum() == bench["insertable_tasks"]
    ok = np.array([r["success"] for r in rows])
    attempts = np.array([r["attempts"] for r in rows], float)
    gave_up = np.array([r["gave_up"] for r in rows])
    assert float(np.mean(ok[insertable])) == pytest.approx(bench["success_rate"])
    assert float(np.mean(attempts[ok])) == pytest.approx(bench["mean_attempts_success"])
    assert float(np.mean(gave_up[insertable])) == pytest.approx(bench["false_give_up_rate"])
    returns = np.array([r["return"] for r in rows])
    assert float(np.mean(returns[insertable])) == pytest.approx(bench["mean_reward_eq6"] + bench["t_comp_per_task_s"], abs=1e-9)
    # Some of these tasks need a turn: translation alone inserts fewer than the turned search.
    by_translation = bench["translation_insertable_tasks"]
    assert by_translation < insertable.sum() and ok.sum() > 0


@pytest.mark.slow
def test_insert_env_turns_the_socket_to_the_agents_yaw():
    """Full physics (the fast cell), a DIP-14 socket, the board perceived 30 mrad turned
    (its end pins' holes 0.26 mm off, delta = 0.17 mm): through Insert-v0 the attempt at the
    perceived pose collides and is observed with its yaw 0; the one turned by -30 mrad
    inserts, OCCT's measured yaw within its tolerance of the agent's."""
    from drake_insert.scenario import FAST_SCENARIO

    theta = 0.03
    overrides = [
        f"component.footprint={PartFootprint('dip14_socket')}",
        "instance.sample_defects=false",
        "instance.sample_perception_error=false",
        "perception.sigma_yaw_rad=0.01",
        f"instance.perception_yaw_error_rad=[{theta}]",
    ]
    env = gym.make(drake_insert.gym.INSERT_ID, overrides=overrides).unwrapped
    assert env.action_space["yaw_rad"].high[0] == pytest.approx(0.1)
    check_env(env, skip_render_check=True)
    env.reset(options={"episode_seed": 0})
    observation, reward, terminated, _, _ = env.step(_Act())
    assert not terminated and observation["failed_mask"][0] == 1 and observation["failed_yaw_rad"][0] == 0.0
    observation, reward, terminated, _, info = env.step(_Act(yaw_rad=-theta))
    report = info["report"]
    assert terminated and report["success"], report["reason"]
    assert report["attempts"] == 2 and report["collisions"] == 1 and report["collisions_undetected"] == 0
    assert report["attempted_yaw_rad"] == [0.0, -theta]
    scenario = LoadScenario(FAST_SCENARIO, overrides)
    assert abs(report["final_yaw_rad"] + theta) <= scenario.occt.reached_yaw_tolerance_rad
    assert report["max_contact_force_N"] < 20.0 and reward == report["reward"]


@pytest.mark.slow
def test_insert_control_env_turns_the_goal_and_the_physics_decides():
    """InsertControl-v0 with a board yaw error: the action has a yaw step (sigma_theta per
    step), the observation the measured and the goal yaw. A DIP-14 whose board is perceived
    30 mrad turned (end holes 0.26 mm off, delta = 0.17 mm): straight down presses the pins
    on the board to the 5 N limit; turning -10 mrad on each of the first three steps down
    inserts."""
    overrides = [
        f"component.footprint={PartFootprint('dip14_socket')}",
        "instance.sample_defects=false",
        "instance.sample_perception_error=false",
        "perception.sigma_yaw_rad=0.01",
        "instance.perception_yaw_error_rad=[0.03]",
    ]
    env = gym.make(drake_insert.gym.INSERT_CONTROL_ID, overrides=overrides)
    assert env.action_space.shape == (4,) and env.observation_space.shape == (14,)
    assert env.unwrapped.step_yaw_rad == 0.01 and env.observation_space.high[13] == pytest.approx(0.1)
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: \[0.0, 0.0, -1.0\]: expected 4 numbers \(dx, dy, dz, dyaw\)"):
        env.step([0.0, 0.0, -1.0])
    for turn_steps, want in ((0, "failure"), (3, "success")):
        env.reset(seed=1)
        done, steps, total = False, 0, 0.0
        while not done:
            action = np.array([0.0, 0.0, -1.0, -1.0 if steps < turn_steps else 0.0])
            observation, reward, terminated, truncated, info = env.step(action)
            steps, done, total = steps + 1, terminated or truncated, total + reward
        assert terminated and info["outcome"].startswith(want), info
        assert observation[13] == pytest.approx(-0.01 * turn_steps)  # the goal's yaw
        if want == "success":  # turned with the goal: within 3 mrad (the end pins 0.03 mm) at the depth
            assert abs(observation[12] + 0.03) < 0.003
            assert info["peak_force_N"] < 5.0
            assert total == pytest.approx(-info["sim_time_s"] - 0.1 * info["peak_force_N"], abs=1e-9)
        else:
            assert total <= -100.0
            assert info["peak_force_N"] > 5.0 and abs(observation[12]) < 0.005  # not turned (the press: ~2 mrad)
