"""What every adaptation policy offers SIA: a proposal, and the policy protocol."""

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from drake_insert.cell.contact_observation import AveragedWrench


@dataclass
class Proposal:
    """The next pose to try and what the policy believes about it."""

    xy_m: np.ndarray  # (2,) socket offset relative to the perceived nominal pose
    success_probability: float  # the policy's estimate in [0, 1]; nan if it has none
    uninsertable: bool  # the policy gives up: it believes no pose will succeed
    # P(the task is insertable at all | every failure so far); nan if the policy has no estimate.
    insertable_probability: float = math.nan
    # The socket's yaw about its z axis from the perceived nominal orientation (rad); a
    # policy that searches (x, y) only leaves it 0.
    yaw_rad: float = 0.0


def AttemptedPose(proposal: Proposal) -> np.ndarray:
    """The pose a policy is told about: the offset (x, y), or (x, y, theta) when the
    proposal turns the socket (so a translation-only policy sees exactly what it proposed)."""
    xy = np.asarray(proposal.xy_m, float).reshape(2)
    return xy if proposal.yaw_rad == 0.0 else np.append(xy, float(proposal.yaw_rad))


class AdaptationPolicy(Protocol):
    def reset(self, seed: int) -> None: ...  # new task; deterministic given seed

    def propose(self) -> Proposal: ...  # next pose to try

    # The last tried pose collided: its offset (x, y), or (x, y, theta) for a turned attempt
    # (AttemptedPose); wrench: the averaged tared wrench of the collision
    # (cell.contact_observation.AveragedWrench) where the cell measured one, else None.
    def report_failure(self, xy_m: np.ndarray, wrench: AveragedWrench | None = None) -> None: ...
