"""Every adaptation policy by name: the one place that lists them."""

from typing import Protocol

from drake_insert.cell.components import (
    BoardSpec,
    ComponentSpec,
    DefectModel,
    tolerance_m,
)
from drake_insert.systems.pim.api import AdaptationPolicy
from drake_insert.systems.pim.baselines import RandomPolicy, SpiralPolicy
from drake_insert.systems.pim.config import PimConfig
from drake_insert.systems.pim.contact import ContactPimPolicy
from drake_insert.systems.pim.search import GreedyReferencePolicy, PimPolicy

POLICY_NAMES = ("pim", "random", "spiral", "greedy")


class CellSpecs(Protocol):
    """What a policy knows of the cell (a Scenario has these)."""

    component: ComponentSpec
    board: BoardSpec
    defects: DefectModel


def MakePolicy(name: str, cell: CellSpecs, pim_config: PimConfig) -> AdaptationPolicy:
    """A benchmark policy by name. Random samples with PIM's assumed Sigma; the spiral's
    pitch is the tolerance delta. PIM's feedback is pim_config.feedback on every part
    (contact PIM handles per-pin tolerances, locating pegs and the (x, y, theta) search)."""
    c, b, d = cell.component, cell.board, cell.defects
    if name == "pim":
        if pim_config.feedback == "contact":
            return ContactPimPolicy(pim_config, c, b, d)
        return PimPolicy(pim_config, c, b, d)
    if name == "greedy":
        return GreedyReferencePolicy(pim_config, c, b, d)
    if name == "random":
        return RandomPolicy(pim_config.sigma_x_m, pim_config.sigma_y_m)
    if name == "spiral":
        return SpiralPolicy(tolerance_m(c, b))
    raise ValueError(f"policy: unknown name {name!r} (allowed: {', '.join(POLICY_NAMES)})")
