"""The simulated insertion cell as a Diagram with named ports (stations/hardware.py has the
same ports on the robot).

Exported ports, identical for every station:
  inputs   joint_trajectory      abstract PiecewisePolynomial of the 6 UR10 joints (absolute time)
           tare_request          1-vector counter; each change zeroes the F/T sensor
  outputs  measured_joint_state  12-vector (q, q̇) of the UR10
           tool_pose             abstract RigidTransform X_WS of the socket frame S
           tared_wrench          6-vector [f; τ] on the tool from the environment, sensor frame
           contact_force_W       3-vector ground-truth pin–board contact force (simulation)
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    CollisionFilterDeclaration,
    GeometrySet,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Role,
)
from pydrake.math import RigidTransform
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_insert.cell.arm import (
    FT_SENSOR_WELD,
    AddArmWithTool,
    MakeArmPlant,
)
from drake_insert.cell.components import ComponentInstance
from drake_insert.cell.kinematics import CellPoses, ComputeCellPoses, SocketKinematics
from drake_insert.cell.models import AddBoard
from drake_insert.scenario import SampleComponentInstance, Scenario
from drake_insert.systems.ft_sensor import ContactForceMonitor, FtSensor, FtSensorModel
from drake_insert.systems.sim_ur_driver import SimUrDriver


class ToolPose(LeafSystem):
    """Forward kinematics of the measured joint state: X_WS of the socket frame."""

    def __init__(self, arm_plant: MultibodyPlant):
        super().__init__()
        self._kinematics = SocketKinematics(arm_plant)
        self.DeclareVectorInputPort("measured_joint_state", 12)
        self.DeclareAbstractOutputPort("tool_pose", lambda: AbstractValue.Make(RigidTransform()), self._calc)

    def _calc(self, context, output):
        output.set_value(self._kinematics.X_WS(self.get_input_port(0).Eval(context)[:6]))


def MakeStation(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    instance: ComponentInstance | None = None,
) -> tuple[Diagram, CellPoses]:
    """Builds the simulated station diagram for the scenario and returns it with the cell's
    poses (stations/hardware.py builds the same ports on the robot)."""
    instance = instance or SampleComponentInstance(scenario)
    # The controller's model carries what the compliant grasp carries.
    ur10_parameters = scenario.hardware.arm_parameters()
    arm_plant, _ = MakeArmPlant(scenario.component, payload_kg=scenario.gripper.moving_mass_kg, ur10_parameters=ur10_parameters)
    poses = ComputeCellPoses(scenario.component, scenario.board, scenario.task, instance, arm_plant)

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    hydroelastic = scenario.plant.contact_model != "point"
    arm = AddArmWithTool(
        plant, scenario.component, instance, scenario.contact, hydroelastic, scenario.gripper, ur10_parameters=ur10_parameters
    )
    board_geometries = AddBoard(
        plant, scenario.component, scenario.board, poses.X_WB_true, scenario.contact, hydroelastic, visuals=meshcat is not None
    )
    plant.Finalize()
    plant.SetDefaultPositions(arm.ur10, poses.q_start)
    _ExcludeCollisionsWithinArm(plant, scene_graph, arm, board_geometries)

    controller = builder.AddNamedSystem(
        "controller",
        InverseDynamicsController(
            arm_plant,
            kp=np.full(6, scenario.driver.kp_per_s2),
            ki=np.zeros(6),
            kd=np.full(6, scenario.driver.kd_per_s),
            has_reference_acceleration=True,
        ),
    )
    driver = builder.AddNamedSystem(
        "driver",
        SimUrDriver(
            poses.q_start,
            scenario.driver.rate_hz,
            scenario.driver.latency_s,
            scenario.driver.latency_jitter_s,
            scenario.random_seed,
        ),
    )
    builder.Connect(plant.get_state_output_port(arm.ur10), controller.get_input_port_estimated_state())
    builder.Connect(driver.GetOutputPort("desired_state"), controller.get_input_port_desired_state())
    builder.Connect(driver.GetOutputPort("desired_acceleration"), controller.get_input_port_desired_acceleration())
    builder.Connect(controller.get_output_port_control(), plant.get_actuation_input_port(arm.ur10))
    # The compliant grasp holds its joint at 0, with the weight it carries fed forward.
    socket_mass = plant.GetBodyByName("socket", arm.socket).default_mass()
    grasp_hold = builder.AddNamedSystem("grasp_hold", ConstantVectorSource(np.zeros(2)))
    grasp_weight = builder.AddNamedSystem("grasp_weight", ConstantVectorSource([socket_mass * 9.81]))
    builder.Connect(grasp_hold.get_output_port(), plant.get_desired_state_input_port(arm.socket))
    builder.Connect(grasp_weight.get_output_port(), plant.get_actuation_input_port(arm.socket))

    ft = scenario.ft_sensor
    sensor = builder.AddNamedSystem(
        "ft_sensor",
        FtSensor(
            plant,
            plant.GetJointByName(FT_SENSOR_WELD, arm.tool).index(),
            FtSensorModel(
                np.asarray(ft.bias_N, float),
                ft.noise_std_N,
                ft.dropout_probability,
                scenario.random_seed,
                ft.range_N,
                nonfinite_from_tick=_NonfiniteFromTick(scenario.faults.ft_nonfinite_after_s, ft.rate_hz),
            ),
            ft.rate_hz,
        ),
    )
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.GetInputPort("reaction_forces"))
    monitor = builder.AddNamedSystem(
        "contact_monitor",
        ContactForceMonitor(plant, plant.GetBodyByName("socket", arm.socket), board_geometries),
    )
    builder.Connect(plant.get_contact_results_output_port(), monitor.get_input_port(0))
    tool_pose = builder.AddNamedSystem("tool_pose", ToolPose(arm_plant))
    builder.Connect(plant.get_state_output_port(arm.ur10), tool_pose.get_input_port(0))

    builder.ExportInput(driver.GetInputPort("joint_trajectory"), "joint_trajectory")
    builder.ExportInput(sensor.GetInputPort("tare_request"), "tare_request")
    builder.ExportOutput(plant.get_state_output_port(arm.ur10), "measured_joint_state")
    builder.ExportOutput(tool_pose.get_output_port(0), "tool_pose")
    builder.ExportOutput(sensor.GetOutputPort("tared_wrench"), "tared_wrench")
    builder.ExportOutput(monitor.get_output_port(0), "contact_force_W")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")

    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration))
        ContactVisualizer.AddToBuilder(
            builder, plant, meshcat, ContactVisualizerParams(newtons_per_meter=200.0, force_threshold=0.05)
        )
    diagram = builder.Build()
    diagram.set_name("station")
    return diagram, poses


def _ExcludeCollisionsWithinArm(plant, scene_graph, arm, board_geometries) -> None:
    """The arm, tool and socket never collide with each other (the socket is held), and only
    the pins touch the board: the arm's own geometry stays centimetres above it in every
    insertion, and checking it against the board's boxes would cost most of a step."""

    def geometries(instances):
        found = GeometrySet()
        for instance in instances:
            for i in plant.GetBodyIndices(instance):
                found.Add(plant.GetCollisionGeometriesForBody(plant.get_body(i)))
        return found

    manager = scene_graph.collision_filter_manager()
    manager.Apply(CollisionFilterDeclaration().ExcludeWithin(geometries([arm.ur10, arm.tool, arm.socket])))
    manager.Apply(CollisionFilterDeclaration().ExcludeBetween(geometries([arm.ur10, arm.tool]), GeometrySet(board_geometries)))


def _NonfiniteFromTick(after_s: float, rate_hz: float) -> int:
    """The first sensor sample of faults.ft_nonfinite_after_s (-1: the fault is off)."""
    return -1 if after_s < 0 else round(after_s * rate_hz)
