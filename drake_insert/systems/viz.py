"""What the framework thinks, drawn in Meshcat beside the MeshcatVisualizer's scene.

`InsertionVisualizer` draws SIA's mode (a lamp beside the board, one colour per mode),
OCCT's planned path p_WS(t) (a line strip per plan), PIM's belief (its history-consistent
samples as points on the board plane) and the proposed x̂*: one disc per pin on the board
plane, at that pin's hole moved by x̂*, of that pin's own tolerance δ_k = r_hole,k − r_pin,k
(a part with mixed drills gets discs of several sizes; `ProposalDiscs`). `MakeMeshcat`
serves Meshcat on localhost only; `WriteRecording` saves a recorded episode as one
self-contained html file.

Meshcat animations hold only transforms and properties, not new objects, so every plan
and every belief gets its own object, shown from its time on by an animated `visible`
property: the live page and the recorded replay show the same scene at every time.
"""

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Cylinder, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from drake_insert.common.files import WriteAtomically
from drake_insert.systems.policy import ProposalMessage
from drake_insert.systems.sia import Mode

ROOT = "/drake_insert"
SIA_STATE = f"{ROOT}/sia_state"  # children: one lamp per Mode name
OCCT_PATH = f"{ROOT}/occt_path"  # children: one line strip per plan, 0, 1, ...
BELIEF = f"{ROOT}/belief"  # children: one point cloud per proposal id
PROPOSAL = f"{ROOT}/proposal"  # children: one disc per pin, pin0, pin1, ...

MODE_RGBA = {
    Mode.INIT: Rgba(0.6, 0.6, 0.6, 1.0),
    Mode.ALIGN: Rgba(0.15, 0.35, 1.0, 1.0),
    Mode.INSERT: Rgba(1.0, 0.75, 0.0, 1.0),
    Mode.SAFE: Rgba(0.95, 0.05, 0.05, 1.0),
    Mode.RELEASE: Rgba(0.0, 0.85, 0.85, 1.0),
    Mode.DONE: Rgba(0.45, 0.95, 0.0, 1.0),  # yellow-green: apart from the board's green
    Mode.FAILED: Rgba(0.75, 0.0, 0.75, 1.0),
}
OCCT_PATH_RGBA = Rgba(1.0, 0.4, 0.0, 1.0)
BELIEF_RGBA = Rgba(0.55, 0.2, 0.9, 1.0)
PROPOSAL_RGBA = Rgba(1.0, 0.1, 0.6, 0.8)

# Where things sit in the perceived board frame B (top surface at z = 0), in metres.
LAMP_P_BL_M = np.array([0.026, 0.0, 0.004])  # just off the board's +x edge (40 mm board)
LAMP_RADIUS_M = 0.003
BELIEF_HEIGHT_M = 1e-4  # above the board surface, so the points are not hidden in it
BELIEF_POINT_SIZE_M = 1e-4
OCCT_PATH_SAMPLES = 50


def MakeMeshcat(port: int | None = None) -> Meshcat:
    """Meshcat on localhost only (never a public interface), on `port` or the first free
    one in 7000-7099."""
    return Meshcat(MeshcatParams(host="localhost", port=port))


def WaitForBrowser(meshcat: Meshcat, timeout_s: float, poll_s: float = 0.1) -> bool:
    """Waits until a browser has connected to meshcat (True) or timeout_s has passed."""
    deadline_s = time.monotonic() + timeout_s
    while meshcat.GetNumActiveConnections() == 0:
        if time.monotonic() >= deadline_s:
            return False
        time.sleep(poll_s)
    return True


def WriteRecording(meshcat: Meshcat, path: str | Path) -> None:
    """Stops and publishes the recording, then writes meshcat's self-contained replay
    (StaticHtml) to `path` through a temporary file: never half-written."""
    meshcat.StopRecording()
    meshcat.PublishRecording()
    html = meshcat.StaticHtml()
    WriteAtomically(path, html.encode())


@dataclass(frozen=True)
class ProposalDisc:
    """One pin's disc of the proposal: where in the proposal's frame (the perceived board
    frame moved by x̂*) and how wide (the pin's tolerance: its axis inserts inside it)."""

    path: str
    p_PD_m: tuple[float, float]
    radius_m: float


def ProposalDiscs(hole_xy_m: np.ndarray, pin_tolerances_m: np.ndarray) -> list[ProposalDisc]:
    """The proposal's discs: one per pin (and peg), centred on its nominal hole (K, 2) in
    B, of radius its own δ_k (K,)."""
    holes = np.asarray(hole_xy_m, float).reshape(-1, 2)
    radii = np.broadcast_to(np.asarray(pin_tolerances_m, float), (len(holes),))
    return [ProposalDisc(f"{PROPOSAL}/pin{k}", (float(x), float(y)), float(r)) for k, ((x, y), r) in enumerate(zip(holes, radii))]


def _Drawable(span_s: tuple[float, ...]) -> bool:
    """Whether a trajectory's time span is a plan to draw (a hold spans all time)."""
    return len(span_s) == 2 and bool(np.all(np.isfinite(span_s))) and span_s[1] > span_s[0]


@dataclass(frozen=True)
class _Shown:
    """What has been sent to meshcat: the mode lit, the time span of OCCT's current
    trajectory (drawn as plan num_plans - 1 unless it is a hold), and the proposal whose
    belief is drawn."""

    mode: int = -1
    plan_span_s: tuple[float, ...] = ()
    num_plans: int = 0
    proposal_id: int = -1


class InsertionVisualizer(LeafSystem):
    """Draws SIA's mode, OCCT's plan and the policy's belief and proposal in meshcat.

    Inputs: mode (1-vector, SIA Mode), cartesian_trajectory (PiecewisePolynomial p_WS(t)
    from OCCT), proposal (ProposalMessage) and belief ((N, 2) board-plane offsets from the
    perceived nominal pose, m). hole_xy_m (K, 2) are the nominal holes in B and
    pin_tolerances_m (K,) each pin's δ_k: the proposal's discs. Every period_s it sends only what changed; what it has sent
    is its state, so that the comparison is explicit (meshcat calls are its only effect,
    each stamped with the sim time for a recording)."""

    def __init__(
        self,
        meshcat: Meshcat,
        X_WB_perceived: RigidTransform,
        hole_xy_m: np.ndarray,
        pin_tolerances_m: np.ndarray,
        period_s: float = 0.05,
    ):
        super().__init__()
        self._meshcat = meshcat
        self._X_WB = X_WB_perceived
        self._discs = ProposalDiscs(hole_xy_m, pin_tolerances_m)
        self._mode = self.DeclareVectorInputPort("mode", 1)
        self._trajectory = self.DeclareAbstractInputPort(
            "cartesian_trajectory", AbstractValue.Make(PiecewisePolynomial(np.zeros((3, 1))))
        )
        self._proposal = self.DeclareAbstractInputPort("proposal", AbstractValue.Make(ProposalMessage()))
        self._belief = self.DeclareAbstractInputPort("belief", AbstractValue.Make(np.zeros((0, 2))))
        self._shown = self.DeclareAbstractState(AbstractValue.Make(_Shown()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)
        self.DeclareForcedPublishEvent(self._light_final_mode)

    def board_point_W(self, xy_m: np.ndarray, height_m: float = 0.0) -> np.ndarray:
        """World position of board-plane offsets xy (..., 2) at height_m above the board."""
        xy = np.asarray(xy_m, float).reshape(-1, 2)
        p_B = np.column_stack([xy, np.full(len(xy), height_m)])
        return cast(np.ndarray, (self._X_WB.rotation().matrix() @ p_B.T).T + self._X_WB.translation())

    def _initialize(self, context: Any, state: Any) -> None:
        """Clears a previous episode's drawing, builds the lamp and the proposal's discs, and
        points the camera at the board."""
        meshcat, t = self._meshcat, context.get_time()
        meshcat.Delete(ROOT)
        X_WL = RigidTransform(self._X_WB.rotation(), self._X_WB.multiply(LAMP_P_BL_M))
        meshcat.SetTransform(SIA_STATE, X_WL)
        for mode, rgba in MODE_RGBA.items():
            meshcat.SetObject(f"{SIA_STATE}/{mode.name}", Sphere(LAMP_RADIUS_M), rgba)
            meshcat.SetProperty(f"{SIA_STATE}/{mode.name}", "visible", False, t)
        for disc in self._discs:
            meshcat.SetObject(disc.path, Cylinder(disc.radius_m, 2e-5), PROPOSAL_RGBA)
            meshcat.SetTransform(disc.path, RigidTransform([*disc.p_PD_m, 0.0]))
        meshcat.SetProperty(PROPOSAL, "visible", False, t)
        p_WB = self._X_WB.translation()
        meshcat.SetCameraPose(p_WB + np.array([-0.055, -0.07, 0.028]), p_WB + np.array([0.0, 0.0, 0.004]))
        state.get_mutable_abstract_state(self._shown).set_value(self._draw(context, _Shown()))

    def _light_final_mode(self, context: Any) -> None:
        """Lights the current mode only, stateless: an episode stops as soon as SIA is DONE
        or FAILED, before the next periodic update; RunEpisode forces this publish then."""
        mode = Mode(int(self._mode.Eval(context)[0]))
        for m in Mode:
            self._meshcat.SetProperty(f"{SIA_STATE}/{m.name}", "visible", m == mode, context.get_time())

    def _update(self, context: Any, state: Any) -> None:
        shown = context.get_abstract_state(self._shown).get_value()
        new = self._draw(context, shown)
        if new != shown:
            state.get_mutable_abstract_state(self._shown).set_value(new)

    def _draw(self, context: Any, shown: _Shown) -> _Shown:
        """Sends what differs from `shown`; returns what is shown now."""
        meshcat, t = self._meshcat, context.get_time()
        mode = int(self._mode.Eval(context)[0])
        if mode != shown.mode:
            if shown.mode >= 0:
                meshcat.SetProperty(f"{SIA_STATE}/{Mode(shown.mode).name}", "visible", False, t)
            meshcat.SetProperty(f"{SIA_STATE}/{Mode(mode).name}", "visible", True, t)

        trajectory = self._trajectory.Eval(context)
        span = (trajectory.start_time(), trajectory.end_time())
        num_plans = shown.num_plans
        if span != shown.plan_span_s:
            if _Drawable(shown.plan_span_s):
                meshcat.SetProperty(f"{OCCT_PATH}/{num_plans - 1}", "visible", False, t)
            if _Drawable(span):
                path = f"{OCCT_PATH}/{num_plans}"
                times_s = np.linspace(span[0], span[1], OCCT_PATH_SAMPLES)
                meshcat.SetLine(path, trajectory.vector_values(times_s), 2.0, OCCT_PATH_RGBA)
                meshcat.SetProperty(path, "visible", False, 0.0)
                meshcat.SetProperty(path, "visible", True, t)
                num_plans += 1

        proposal = self._proposal.Eval(context)
        if proposal.proposal_id != shown.proposal_id and proposal.proposal_id >= 0:
            self._draw_belief(proposal, np.asarray(self._belief.Eval(context), float).reshape(-1, 2), shown.proposal_id, t)
        proposal_id = max(shown.proposal_id, proposal.proposal_id)
        return _Shown(mode, span, num_plans, proposal_id)

    def _draw_belief(self, proposal: ProposalMessage, points_m: np.ndarray, previous_id: int, t: float) -> None:
        meshcat = self._meshcat
        if previous_id >= 0:
            meshcat.SetProperty(f"{BELIEF}/{previous_id}", "visible", False, t)
        cloud = PointCloud(len(points_m), Fields(BaseField.kXYZs))
        cloud.mutable_xyzs()[:] = self.board_point_W(points_m, BELIEF_HEIGHT_M).T
        path = f"{BELIEF}/{proposal.proposal_id}"
        meshcat.SetObject(path, cloud, BELIEF_POINT_SIZE_M, BELIEF_RGBA)
        meshcat.SetProperty(path, "visible", False, 0.0)
        meshcat.SetProperty(path, "visible", True, t)
        p_WP = self.board_point_W(proposal.xy_m, 0.5 * BELIEF_HEIGHT_M)[0]
        # Cylinder axes are z; the disc lies flat on the board plane.
        meshcat.SetTransform(PROPOSAL, RigidTransform(self._X_WB.rotation(), p_WP), t)
        meshcat.SetProperty(PROPOSAL, "visible", True, t)
