"""The UR10 with its F/T sensor, gripper and grasped socket, added to a MultibodyPlant.

Used by the simulated station (with the socket's contact geometry) and by the arm-only
plants that OCCT's inverse kinematics and the inverse-dynamics controller need."""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drake_insert.components import ComponentInstance, ComponentSpec
from drake_insert.models import (
    JOINT_NAMES,
    MODELS_DIR,
    TOOL_SDF_URL,
    UR10_SDF_URL,
    ContactProperties,
    SocketSdf,
)

SOCKET_FRAME = "socket"  # the socket body frame is S (pin-tip centre, z up)
FLANGE_FRAME = "tool0"
FT_SENSOR_WELD = "ft_sensor_weld"


@dataclass
class ArmInstances:
    ur10: ModelInstanceIndex
    tool: ModelInstanceIndex
    socket: ModelInstanceIndex


def MakeParser(plant: MultibodyPlant) -> Parser:
    """A parser that resolves package://drake_insert/ to models/ (nothing is downloaded)."""
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS_DIR / "package.xml"))
    return parser


def X_GraspSocket(component: ComponentSpec) -> RigidTransform:
    """Pose of S in the gripper's grasp frame: the grasp holds the top of the socket body."""
    return RigidTransform([0.0, 0.0, -(component.pin_length_m + component.body_size_m[2])])


def AddArmWithTool(
    plant: MultibodyPlant,
    component: ComponentSpec,
    instance: ComponentInstance | None = None,
    contact: ContactProperties | None = None,
    hydroelastic: bool = True,
) -> ArmInstances:
    """Adds the UR10 welded to the world at its base, the tool welded to the flange, and the
    socket welded in the grasp. With `instance` None the socket has no bent pins and no
    contact geometry (for IK and control plants)."""
    parser = MakeParser(plant)
    (ur10,) = parser.AddModelsFromUrl(UR10_SDF_URL)
    (tool,) = parser.AddModelsFromUrl(TOOL_SDF_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", ur10))
    plant.WeldFrames(plant.GetFrameByName(FLANGE_FRAME, ur10), plant.GetFrameByName("ft_sensor", tool))
    nominal = instance or ComponentInstance(
        pin_offsets_m=np.zeros((component.num_pins, 2)), perception_error_m=np.zeros(2)
    )
    sdf = SocketSdf(component, nominal, contact or ContactProperties(), hydroelastic)
    if instance is None:
        sdf = _strip_collisions(sdf)
    parser.SetAutoRenaming(True)
    (socket,) = parser.AddModelsFromString(sdf, "sdf")
    plant.WeldFrames(
        plant.GetFrameByName("grasp", tool), plant.GetFrameByName(SOCKET_FRAME, socket), X_GraspSocket(component)
    )
    return ArmInstances(ur10=ur10, tool=tool, socket=socket)


def MakeArmPlant(component: ComponentSpec, time_step: float = 0.0) -> tuple[MultibodyPlant, ArmInstances]:
    """A finalized plant with only the arm, tool and nominal socket (no contact geometry)."""
    plant = MultibodyPlant(time_step)
    arm = AddArmWithTool(plant, component)
    plant.Finalize()
    return plant, arm


def ArmJointIndices(plant: MultibodyPlant, ur10: ModelInstanceIndex) -> list[int]:
    """Position indices of the six UR10 joints, in joint order."""
    return [plant.GetJointByName(name, ur10).position_start() for name in JOINT_NAMES]


def _strip_collisions(sdf: str) -> str:
    out, start = [], 0
    while (i := sdf.find("<collision", start)) >= 0:
        out.append(sdf[start:i])
        start = sdf.index("</collision>", i) + len("</collision>")
    out.append(sdf[start:])
    return "".join(out)
