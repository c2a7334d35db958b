"""Yaw: a board yaw error in the perception model, the geometric task simulator, PIM's
(x, y, theta) search, the physics (the board's true frame turned against the perceived one)
and OCCT tracking a commanded yaw."""

import math

import numpy as np
import pytest

from drake_insert.cell.components import (
    BoardSpec,
    ComponentSpec,
    DefectModel,
    InstanceConfig,
    PerceptionModel,
    is_insertable,
    sample_instance,
    tolerance_m,
)
from drake_insert.episode.tasks import RunTask, Task
from drake_insert.systems.pim.config import PimConfig
from drake_insert.systems.pim.search import PimPolicy

MM = 1e-3


def Dip40() -> tuple[ComponentSpec, BoardSpec]:
    """A DIP-40 socket's pin field (2 x 20, 2.54 mm pitch, rows 15.24 mm apart, Ø0.46 mm
    pins into Ø0.8 mm holes: delta 0.17 mm), 48.3 mm from the first pin to the last."""
    c = ComponentSpec(rows=2, columns=20, pitch_along_row_m=2.54 * MM, pitch_across_rows_m=15.24 * MM, pin_diameter_m=0.46 * MM)
    c.body_size_m = [0.051, 0.0177, 0.0033]
    return c, BoardSpec(hole_diameter_m=0.8 * MM, size_m=[0.07, 0.03])


def test_the_yaw_error_is_drawn_last_and_only_when_its_sigma_is_positive():
    c, defects = ComponentSpec(), DefectModel()
    flat = sample_instance(c, defects, PerceptionModel(), InstanceConfig(), np.random.default_rng(3))
    turned = sample_instance(c, defects, PerceptionModel(sigma_yaw_rad=0.01), InstanceConfig(), np.random.default_rng(3))
    assert flat.perception_yaw_error_rad == 0.0 and turned.perception_yaw_error_rad != 0.0
    # Everything else is drawn exactly as without yaw.
    assert np.array_equal(flat.pin_offsets_m, turned.pin_offsets_m)
    assert np.array_equal(flat.perception_error_m, turned.perception_error_m)
    given = sample_instance(
        c, defects, PerceptionModel(sigma_yaw_rad=0.01), InstanceConfig(perception_yaw_error_rad=[0.02]), np.random.default_rng(3)
    )
    assert given.perception_yaw_error_rad == 0.02


def test_a_turned_board_moves_each_hole_by_its_distance_from_the_centre():
    c, b = Dip40()
    p = c.nominal_pin_xy_m()
    phi = 0.004
    task = Task(np.zeros((40, 2)), np.zeros(2), phi, p)
    miss = np.linalg.norm(task.tip_errors_m(np.zeros(2)), axis=1)
    # |R(phi) p - p| = 2 |p| sin(phi / 2) for every pin.
    assert np.allclose(miss, 2 * np.linalg.norm(p, axis=1) * math.sin(phi / 2), rtol=0, atol=1e-12)
    # Turning the socket by the same angle puts every pin on its hole.
    assert np.max(np.abs(task.tip_errors_m(np.array([0.0, 0.0, phi])))) < 1e-15
    assert task.feasible(np.array([0.0, 0.0, phi]), tolerance_m(c, b))


def test_a_yaw_error_that_no_translation_inserts_is_inserted_by_the_xy_theta_pim():
    """The constructed case: a DIP-40 pin field, the board turned by 12 mrad (0.69 deg) and
    moved by (0.05, -0.03) mm. The end pins' holes are 0.30 mm off their pins, against
    delta = 0.17 mm: no offset (x, y) inserts (the exact 2-D test) and the translation-only
    PIM does not; a turn does, and the (x, y, theta) PIM finds it within 20 attempts."""
    c, b = Dip40()
    delta = tolerance_m(c, b)
    task = Task(np.zeros((40, 2)), np.array([0.05 * MM, -0.03 * MM]), 0.012, c.nominal_pin_xy_m())
    assert not task.insertable(delta) and not is_insertable(task.tip_errors_m(np.zeros(2)), delta)
    assert task.insertable(delta, turn=True)
    defects = DefectModel(p_bend=0.0)
    xy_only = PimPolicy(PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4), c, b, defects)
    turning = PimPolicy(PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4, sigma_yaw_rad=0.006), c, b, defects)
    assert not RunTask(xy_only, task, delta, 20, 0).success
    for seed in range(2):
        turned = RunTask(turning, task, delta, 20, seed)
        assert turned.success and turned.attempts <= 20, (seed, turned)


def test_the_contact_pim_searches_x_y_theta_too():
    """A constructed case with contact feedback: a 1 x 12 row of the DIP-40's pins (27.9 mm
    long), the board turned by 20 mrad (its end holes 0.28 mm off, against delta = 0.17
    mm: no offset inserts). Each failure brings its simulated wrench (the turned pins
    touching where they miss their holes); the (x, y, theta) contact PIM inserts it
    without giving up."""
    from drake_insert.cell.components import pin_tolerances_m
    from drake_insert.episode.tasks import TaskWrenchModel
    from drake_insert.systems.pim.contact import ContactPimPolicy

    c = ComponentSpec(rows=1, columns=12, pitch_along_row_m=2.54 * MM, pin_diameter_m=0.46 * MM)
    c.body_size_m = [0.031, 0.0025, 0.0033]
    b = BoardSpec(hole_diameter_m=0.8 * MM, size_m=[0.05, 0.02])
    delta = tolerance_m(c, b)
    task = Task(np.zeros((12, 2)), np.array([0.05 * MM, -0.03 * MM]), 0.02, c.nominal_pin_xy_m())
    assert not task.insertable(delta) and task.insertable(delta, turn=True)
    config = PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4, sigma_yaw_rad=0.01)
    policy = ContactPimPolicy(config, c, b, DefectModel(p_bend=0.0))
    assert policy.posterior.all_e.shape[1] == 3 and policy.posterior.tip_offsets_m.shape[-1] == 4
    wrench = TaskWrenchModel.FromComponent(config.contact, c, pin_tolerances_m(c, b))
    result = RunTask(policy, task, delta, 20, 0, wrench)
    assert result.success and not result.gave_up, result
    # A failure's pose reaches the posterior with its yaw.
    assert policy.posterior.failed_xy_m.shape == (result.attempts - 1, 3)


def test_with_sigma_yaw_zero_pim_is_translation_only_and_bit_for_bit_as_before():
    c, b = ComponentSpec(), BoardSpec()
    task = Task(np.array([[2e-4, 0.0]] + [[0.0, 0.0]] * 7), np.array([1.2e-4, -0.5e-4]))
    a = PimPolicy(PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4), c, b, DefectModel())
    a.reset(5)
    first = a.propose()
    assert first.yaw_rad == 0.0 and first.xy_m.shape == (2,)
    assert a.posterior.board_error_m.shape[1] == 2 and a.posterior.tip_offsets_m.shape[-1] == 2
    result = RunTask(a, task, tolerance_m(c, b), 20, 5)
    assert result.success


@pytest.mark.parametrize("sigma_yaw", [0.0, 0.005])
def test_the_yaw_posterior_agrees_with_the_task_simulator(sigma_yaw):
    """PIM's feasibility of a pose for a sample is the task simulator's for that sample."""
    c, b = Dip40()
    pim = PimPolicy(PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4, sigma_yaw_rad=sigma_yaw), c, b, DefectModel())
    pim.reset(1)
    post = pim.posterior
    rng = np.random.default_rng(0)
    delta = tolerance_m(c, b)
    poses = np.column_stack([rng.normal(0, 1e-4, (40, 2)), rng.normal(0, sigma_yaw, 40)])[:, : post.model.pose_dim]
    ok = post.model.feasible(poses, post.tip_offsets_m)
    for n in range(0, 500, 25):
        e = post.board_error_m[n]
        task = Task(post.pin_offsets_m[n], e[:2], float(e[2]) if sigma_yaw else 0.0, c.nominal_pin_xy_m())
        expected = [task.feasible(pose, delta) for pose in poses]
        assert list(ok[:, n]) == expected


def test_occt_turns_the_socket_along_its_axis_to_the_commanded_yaw():
    """Every knot of a plan to a turned goal has S at the planned position and turned about
    z_S by the smoothstep's angle; the last knot at the goal's yaw, at rest."""
    from pydrake.math import RotationMatrix
    from pydrake.multibody.tree import JacobianWrtVariable

    from drake_insert.cell.arm import MakeArmPlant
    from drake_insert.scenario import Scenario
    from drake_insert.systems.occt.config import OcctConfig, Phase
    from drake_insert.systems.occt.planner import CartesianPlanner, YawProfile

    scenario = Scenario()
    plant, _ = MakeArmPlant(scenario.component)
    config = OcctConfig()
    planner = CartesianPlanner(plant, config, RotationMatrix())
    x_a = np.asarray(scenario.board.position_m, float) + np.array([0.0, 0.0, 0.015])
    q_a, why = planner.inverse_kinematics(x_a, scenario.task.seed_joint_positions_rad)
    assert q_a is not None, why
    goal_yaw = 0.012
    plan = planner.plan(x_a, np.zeros(3), x_a + np.array([0.002, -0.001, 0.0]), Phase.ALIGN, q_a, yaw_goal_rad=goal_yaw)
    assert plan.feasible, plan.reason
    yaw, rate = YawProfile(0.0, goal_yaw, config.num_knots, config.time_step_s)
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName("socket")
    W = plant.world_frame()
    for k, q in enumerate(plan.q):
        plant.SetPositions(context, q)
        X_WS = plant.CalcRelativeTransform(context, W, frame)
        assert np.linalg.norm(X_WS.translation() - plan.p_WS_m[k]) <= 1e-9
        assert np.allclose(X_WS.rotation().matrix(), RotationMatrix.MakeZRotation(yaw[k]).matrix(), atol=1e-9)
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, np.zeros(3), W, W)
        qdot = plan.joint_trajectory.EvalDerivative(plan.times_s[k], 1).ravel()
        np.testing.assert_allclose(J @ qdot, np.r_[0.0, 0.0, rate[k], plan.v_WS_m_s[k]], atol=1e-9)
    assert abs(planner.yaw_rad(X_WS.rotation()) - goal_yaw) <= 1e-12 and rate[-1] == 0.0


def test_the_station_has_the_true_board_turned_against_the_perceived_one():
    """With a perception yaw error theta the plant's board (every hole-wall box) is at the
    true pose, and the socket starts aligned with the perceived board: in S the board's
    frame is turned by -theta."""
    from pydrake.math import RigidTransform, RollPitchYaw

    from drake_insert.cell.components import ComponentInstance
    from drake_insert.cell.models import board_boxes
    from drake_insert.scenario import LoadScenario
    from drake_insert.stations.sim import MakeStation

    scenario = LoadScenario("scenarios/paper_cell_point.yaml")
    theta = 0.02
    instance = ComponentInstance(np.zeros((8, 2)), np.array([1e-4, 0.0]), theta)
    station, poses = MakeStation(scenario, instance=instance)
    scene_graph = station.GetSubsystemByName("scene_graph")
    inspector = scene_graph.model_inspector()
    ids = [i for i in inspector.GetAllGeometryIds() if inspector.GetName(i).endswith("board0")]
    assert len(ids) == 1
    centre, _, box_yaw = board_boxes(scenario.component, scenario.board)[0]
    X_WG = inspector.GetPoseInFrame(ids[0])  # anchored: its pose in the world frame
    X_WB = scenario.board.X_WB()
    expected = X_WB.multiply(RigidTransform(RollPitchYaw(0.0, 0.0, box_yaw), centre))
    assert np.allclose(X_WG.GetAsMatrix4(), expected.GetAsMatrix4(), atol=1e-12)
    # The perceived board, and the socket aligned with it, are turned by theta from the true one.
    R_BS = X_WB.rotation().inverse().multiply(poses.R_WS).matrix()
    assert abs(math.atan2(R_BS[1, 0], R_BS[0, 0]) - theta) <= 1e-12
    R_BP = X_WB.rotation().inverse().multiply(poses.X_WB_perceived.rotation()).matrix()
    assert abs(math.atan2(R_BP[1, 0], R_BP[0, 0]) - theta) <= 1e-12


@pytest.mark.slow
def test_a_turned_board_that_no_translation_fits_is_inserted_at_the_commanded_yaw():
    """Full physics (point contact), a DIP-14 socket, the board perceived 30 mrad (1.7 deg)
    turned: its end pins' holes are 0.26 mm off, against delta = 0.17 mm. The attempt at
    the perceived pose collides (detected); the one turned by -30 mrad inserts, with OCCT's
    measured yaw within occt.reached_yaw_tolerance_rad of the command."""
    from drake_insert.cell.components import ComponentInstance
    from drake_insert.cell.parts import PartFootprint
    from drake_insert.episode.run import RunEpisode
    from drake_insert.scenario import LoadScenario
    from drake_insert.systems.policy import ScriptedPolicy

    scenario = LoadScenario("scenarios/paper_cell_point.yaml", [f"component.footprint={PartFootprint('dip14_socket')}"])
    theta = 0.03
    instance = ComponentInstance(np.zeros((14, 2)), np.zeros(2), theta)
    task = Task.FromInstance(instance, scenario.component.nominal_pin_xy_m())
    delta = tolerance_m(scenario.component, scenario.board)
    assert not task.insertable(delta) and task.insertable(delta, turn=True)
    policy = ScriptedPolicy([[0.0, 0.0], [0.0, 0.0]], yaws_rad=[0.0, -theta])
    report = RunEpisode(scenario, policy=policy, instance=instance).report
    assert report["success"], report["reason"]
    assert report["attempts"] == 2 and report["collisions"] == 1 and report["collisions_undetected"] == 0
    assert report["max_contact_force_N"] < 20.0
    assert abs(report["final_yaw_rad"] + theta) <= scenario.occt.reached_yaw_tolerance_rad
    assert report["final_xy_error_m"] <= delta


def test_sia_carries_the_proposed_yaw_into_every_goal_and_the_failure_report():
    """SIA's state machine is unchanged: the attempt's yaw rides along in its align, insert,
    contact and lift goals and in the failed attempt the policy is told about."""
    from pydrake.math import RigidTransform

    from drake_insert.systems.occt.messages import CartesianGoal, OcctStatus
    from drake_insert.systems.policy import ProposalMessage
    from drake_insert.systems.sia import CellFrame, Memory, Mode, Observation, SiaConfig, SiaLogic

    logic = SiaLogic(SiaConfig(), CellFrame(RigidTransform([0.65, 0.2, 0.1]), 0.0025, 0.0002))
    proposal = ProposalMessage(proposal_id=0, failures_seen=0, xy_m=np.array([1e-4, 0.0]), yaw_rad=-0.004)

    def obs(m, state="reached"):
        return Observation(np.array(m.goal.p_WS_m), OcctStatus(state, "", m.goal.goal_id, 1, 0.0), proposal)

    m = Memory(goal=CartesianGoal(np.array([0.65, 0.2, 0.125]), "align", 0))
    m = logic.decide(m, obs(m, "idle"), 0.0)
    yaws = [(m.mode, m.goal.yaw_rad)]
    m = logic.decide(m, obs(m), 0.1)  # aligned: insert
    yaws.append((m.mode, m.goal.yaw_rad))
    m = logic.decide(m, obs(m), 0.2)  # above the board: the contact move
    yaws.append((m.mode, m.goal.yaw_rad))
    m = logic.check_force(m, np.zeros(6), 0.2)  # the zero after the tare
    m = logic.check_force(m, np.array([0.0, 0.0, 3.0, 0, 0, 0]), 0.21)  # a collision: lift
    yaws.append((m.mode, m.goal.yaw_rad))
    assert [mode for mode, _ in yaws] == [Mode.ALIGN, Mode.INSERT, Mode.INSERT, Mode.SAFE]
    assert all(yaw == -0.004 for _, yaw in yaws)
    assert m.failed.yaw_rad == -0.004 and list(m.failed.pose()) == [1e-4, 0.0, -0.004]
    assert m.stats.attempted_yaw_rad == [-0.004]


def test_the_policy_system_passes_the_turned_pose_both_ways():
    """A proposal's yaw reaches SIA's input, and a failure at a turned pose reaches the
    policy as (x, y, theta); an unturned one as (x, y), as before."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_insert.systems.policy import AdaptationPolicySystem, FailedAttempt, ScriptedPolicy

    class Recording(ScriptedPolicy):
        def report_failure(self, xy_m, wrench=None):
            reported.append(np.asarray(xy_m, float).tolist())
            super().report_failure(xy_m, wrench)

    reported: list = []
    policy = Recording([[1e-4, 0.0], [0.0, 2e-4]], yaws_rad=[0.003, 0.0])
    builder = DiagramBuilder()
    system = builder.AddSystem(AdaptationPolicySystem(policy, seed=0, period_s=0.01))
    builder.ExportInput(system.get_input_port(0), "failed")
    diagram = builder.Build()
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    diagram.get_input_port(0).FixValue(context, FailedAttempt())
    simulator.Initialize()
    first = system.GetOutputPort("proposal").Eval(system.GetMyContextFromRoot(context))
    assert first.yaw_rad == 0.003 and list(first.xy_m) == [1e-4, 0.0]
    diagram.get_input_port(0).FixValue(context, FailedAttempt(1, np.array([1e-4, 0.0]), yaw_rad=0.003))
    simulator.AdvanceTo(0.02)
    second = system.GetOutputPort("proposal").Eval(system.GetMyContextFromRoot(context))
    assert second.yaw_rad == 0.0 and list(second.xy_m) == [0.0, 2e-4]
    diagram.get_input_port(0).FixValue(context, FailedAttempt(2, np.array([0.0, 2e-4])))
    simulator.AdvanceTo(0.04)
    assert reported == [[1e-4, 0.0, 0.003], [0.0, 2e-4]]


def test_the_greedy_yaw_grid_is_the_posterior_at_every_grid_pose():
    """GreedyReferencePolicy's 3-D grid (the (x, y) grid at each yaw, each sample tested only
    within its yaw window) gives the posterior's P at every (x, y, theta) of the grid."""
    from drake_insert.systems.pim.posterior import TolerancePosterior

    c, b = Dip40()
    config = PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4, sigma_yaw_rad=0.006, num_samples=400)
    posterior = TolerancePosterior.FromConfig(config, c, b, DefectModel(p_bend=0.05))
    rng = np.random.default_rng(4)
    posterior.reset(rng)
    posterior.condition(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.004]]), rng)
    origin, spacing, shape = np.array([-0.3 * MM, -0.3 * MM]), 0.03 * MM, (21, 21)
    yaws = np.linspace(-0.018, 0.018, 13)
    grid = posterior.grid_success_probability_yaw(origin, spacing, shape, yaws)
    i, j = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    for index, theta in enumerate(yaws):
        poses = np.stack([origin[0] + i * spacing, origin[1] + j * spacing, np.full(shape, theta)], axis=-1)
        want = posterior.success_probability(poses)
        # The same samples fit, up to float32 rounding at a disc's edge (one sample in 400).
        assert np.max(np.abs(grid[index] - want)) <= 1.0 / 400, theta
    assert grid.max() > 0.05 and grid[:, 10, 10].max() > grid[0, 10, 10]  # the turned poses fit more samples
    # The window of a straight-pin sample: 2 L sin(w / 2) = 2 delta for the corner pins
    # L = 50.6 mm apart (6.7 mrad); a bent end pin widens it.
    windows = posterior.yaw_windows_rad()
    corner_m = math.hypot(48.26 * MM, 15.24 * MM)
    assert np.min(windows) == pytest.approx(2 * math.asin(tolerance_m(c, b) / corner_m) + 1e-6, rel=1e-9)
    assert np.max(windows) > np.min(windows)


def test_greedy_in_x_y_theta_inserts_a_yaw_error_the_translation_grid_cannot():
    """The constructed DIP-40 case above: the (x, y) dense grid never inserts it (no offset
    fits), the (x, y, theta) grid (1000 samples, a coarse grid, for speed) does."""
    from drake_insert.systems.pim.search import GreedyReferencePolicy

    c, b = Dip40()
    delta = tolerance_m(c, b)
    task = Task(np.zeros((40, 2)), np.array([0.05 * MM, -0.03 * MM]), 0.012, c.nominal_pin_xy_m())
    defects = DefectModel(p_bend=0.0)
    flat = GreedyReferencePolicy(PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4), c, b, defects, num_samples=2000, grid_spacing_m=4e-5)
    assert not RunTask(flat, task, delta, 20, 0).success
    turning = GreedyReferencePolicy(
        PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4, sigma_yaw_rad=0.006), c, b, defects, grid_spacing_m=4e-5, num_samples_yaw=1000
    )
    assert len(turning.grid_yaw_rad) == 2 * math.ceil(0.024 / (4e-5 / turning_r_max(c))) + 1
    result = RunTask(turning, task, delta, 20, 0)
    assert result.success and result.attempts <= 20, result


def turning_r_max(c: ComponentSpec) -> float:
    return float(np.max(np.linalg.norm(c.nominal_pin_xy_m(), axis=1)))


def _EndsBentLikeATurn(c: ComponentSpec, alpha_rad: float) -> np.ndarray:
    """Pin offsets of a DIP-40 whose two opposite corner pins are bent as a turn by alpha
    about S's origin would move them (d_k = alpha J p_k, 0.25 mm at 10 mrad), the others
    straight."""
    p = c.nominal_pin_xy_m()
    far = np.argsort(-np.linalg.norm(p, axis=1))[:1]
    opposite = int(np.argmin(np.linalg.norm(p + p[far[0]], axis=1)))
    d = np.zeros((40, 2))
    for k in (int(far[0]), opposite):
        d[k] = alpha_rad * np.array([-p[k, 1], p[k, 0]])
    return d


def test_the_turn_aware_insertable_class_counts_bends_that_a_turn_fits():
    """contact.InsertableMaskWithYaw: bends that mimic a turn (the corner pins 0.25 mm each
    way, 0.51 mm apart > 2 delta) fit no translation (InsertableMask: not insertable) but
    fit turned by half that turn; on random DIP-40 bends (p_bend 1/8) it is the task
    simulator's turn test, sample by sample."""
    from drake_insert.systems.pim.contact import InsertableMask, InsertableMaskWithYaw

    c, b = Dip40()
    delta = tolerance_m(c, b)
    p = c.nominal_pin_xy_m()
    d = _EndsBentLikeATurn(c, 0.01)
    task = Task(d, np.zeros(2), 0.0, p)
    assert not InsertableMask(d[None], delta)[0] and not task.insertable(delta)
    assert task.feasible(np.array([0.0, 0.0, -0.005]), delta) and task.insertable(delta, turn=True)
    assert InsertableMaskWithYaw(d[None], delta, p)[0]
    draws = DefectModel(p_bend=0.125).sample_pin_offsets_m(40, np.random.default_rng(2), size=150)
    want = np.array([Task(x, np.zeros(2), 0.0, p).insertable(delta, turn=True) for x in draws])
    got = InsertableMaskWithYaw(draws, delta, p)
    assert np.array_equal(got, want)
    assert np.sum(want & ~InsertableMask(draws, delta)) >= 10  # many fit only turned


def test_contact_pim_with_yaw_classes_its_samples_by_the_turn_test():
    """The contact posterior with yaw: its class prior pi_N is the share of prior bends no
    (x, y, theta) fits, and every sample's class after a reset and a failure is the turn
    test's (the non-insertable ones drawn unpermuted from that bank)."""
    from drake_insert.cell.contact_observation import ContactModelConfig
    from drake_insert.systems.pim.contact import ContactPosterior, InsertableMask, InsertableMaskWithYaw

    c, b = Dip40()
    defects = DefectModel(p_bend=0.06)
    config = PimConfig(sigma_x_m=1e-4, sigma_y_m=1e-4, sigma_yaw_rad=0.0084, num_samples=200, feedback="contact")
    post = ContactPosterior.FromContactConfig(config, ContactModelConfig(), c, b, defects, 0.2, prior_draws=2000)
    draws = defects.sample_pin_offsets_m(40, np.random.default_rng(12345), size=2000)
    by_turn = InsertableMaskWithYaw(draws, tolerance_m(c, b), c.nominal_pin_xy_m())
    assert math.exp(post.log_prior_uninsertable) == pytest.approx(np.mean(~by_turn))
    assert np.mean(~by_turn) < np.mean(~InsertableMask(draws, tolerance_m(c, b))) - 0.02  # the turn fits > 2 % more
    rng = np.random.default_rng(0)
    post.reset(rng)
    post.condition(np.array([[0.0, 0.0, 0.0]]), rng)
    assert np.array_equal(post.all_insertable, InsertableMaskWithYaw(post.all_d, tolerance_m(c, b), c.nominal_pin_xy_m()))
    assert 0 < np.sum(~post.all_insertable) < len(post.all_insertable)
