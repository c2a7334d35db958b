"""What SIA and OCCT exchange: the Cartesian goal and OCCT's status."""

import enum
from dataclasses import dataclass

import numpy as np

from drake_insert.systems.occt.config import Phase


class TrackingState(enum.StrEnum):
    """OCCT's status: no goal yet, tracking a plan, at the goal, or no plan for the goal."""

    IDLE = "idle"
    TRACKING = "tracking"
    REACHED = "reached"
    INFEASIBLE = "infeasible"


@dataclass
class CartesianGoal:
    """Where SIA wants S: p_WS at the task's orientation R_WS turned by yaw_rad about z_S,
    the phase that selects the bounds, and an id that changes whenever SIA sends a new goal
    (only a new id triggers a plan)."""

    p_WS_m: np.ndarray
    phase: Phase
    goal_id: int
    yaw_rad: float = 0.0


@dataclass
class OcctStatus:
    """OCCT's state, with the reason when it is INFEASIBLE."""

    state: TrackingState
    reason: str
    goal_id: int
    plans: int
    last_compute_s: float
