"""The adaptation-policy interface of SIA as a LeafSystem (paper Fig. 2: PIM ↔ SIA).

SIA reports each failed attempt on its `failed_attempt` output (a running count and the
failed offset); the policy system conditions its policy on it and publishes the next
`proposal`. Any object with reset/propose/report_failure (pim.AdaptationPolicy) plugs in:
PIM, its baselines, or a scripted sequence. A policy that raises or takes longer than its
time limit yields a proposal carrying a fault, which SIA turns into a safe stop.

SIA also reports the inserted pose on its `inserted` output; the policy system hands it to
the policy's `report_success` (PIM's online prior update, `pim.prior_update: online`).
The policy lives in the Context's state, which is one episode's; what it learns across
tasks leaves the diagram as `AdaptationPolicySystem.policy(context)` (the episode's
`EpisodeResult.policy`), which the next episode's diagram is built with.
"""

import copy
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_insert.cell.contact_observation import AveragedWrench
from drake_insert.common.validation import Check, CheckFinite
from drake_insert.systems.pim.api import AdaptationPolicy, AttemptedPose, Proposal

# A proposal may turn the socket at most this far from the perceived board (a policy that
# asks for more is at fault: the perception's yaw error is a few mrad).
MAX_YAW_RAD = 0.2


@dataclass
class PolicyConfig:
    """Which adaptation policy proposes the insertion poses, and its limits."""

    name: str = "pim"  # pim | random | spiral | greedy
    period_s: float = 0.005  # how often the policy system looks for a new failure
    timeout_s: float = 5.0  # a proposal taking longer is a fault (SIA stops safely)

    def Validate(self, path: str = "policy") -> None:
        CheckFinite(self, path)
        Check(1e-3 <= self.period_s <= 1.0, f"{path}.period_s", self.period_s, "in [0.001, 1] s")
        Check(0 < self.timeout_s <= 60, f"{path}.timeout_s", self.timeout_s, "in (0, 60] s")


@dataclass
class FailedAttempt:
    """SIA → policy: `failures` attempts have failed so far, the last one at xy_m, with the
    tared wrench [f; tau] (sensor frame, N and N·m) averaged over `wrench_samples` readings
    from the alarm to the start of the lift (0: none measured). `complete` is False while
    SIA is still averaging; the policy conditions on a report once it is complete."""

    failures: int = 0
    xy_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    wrench_G: np.ndarray = field(default_factory=lambda: np.zeros(6))
    wrench_samples: int = 0
    wrench_duration_s: float = 0.0  # the readings' time span (samples x sensor period)
    complete: bool = True
    yaw_rad: float = 0.0  # the failed attempt's yaw (rad)

    def pose(self) -> np.ndarray:
        """The failed pose as the policy proposed it: (x, y), or (x, y, theta) if turned."""
        return AttemptedPose(Proposal(np.asarray(self.xy_m, float), math.nan, False, yaw_rad=self.yaw_rad))

    def averaged_wrench(self) -> AveragedWrench | None:
        if self.wrench_samples <= 0:
            return None
        return AveragedWrench(np.asarray(self.wrench_G, float).copy(), int(self.wrench_samples), float(self.wrench_duration_s))


@dataclass
class InsertedAttempt:
    """SIA → policy: whether the episode's part is inserted, and at which offset."""

    inserted: bool = False
    xy_m: np.ndarray = field(default_factory=lambda: np.zeros(2))


@dataclass
class ProposalMessage:
    """Policy → SIA: the next offset to try, after conditioning on `failures_seen` failures."""

    proposal_id: int = -1  # -1: nothing proposed yet
    failures_seen: int = 0
    xy_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    success_probability: float = float("nan")
    uninsertable: bool = False
    yaw_rad: float = 0.0  # the socket's yaw about z_S from the perceived nominal orientation
    fault: str = ""  # non-empty: the policy failed (raised, timed out); SIA stops safely
    compute_s: float = 0.0


@dataclass
class ScriptedPolicy:
    """Proposes a fixed sequence of offsets (then repeats the last), each turned by the yaw
    of the same index in yaws_rad (none: 0); never gives up."""

    offsets_m: list[npt.ArrayLike]
    _index: int = 0
    yaws_rad: list[float] = field(default_factory=list)

    def reset(self, seed: int) -> None:
        self._index = 0

    def propose(self) -> Proposal:
        i = min(self._index, len(self.offsets_m) - 1)
        xy = np.asarray(self.offsets_m[i], float)
        yaw = float(self.yaws_rad[i]) if i < len(self.yaws_rad) else 0.0
        return Proposal(xy_m=xy, success_probability=float("nan"), uninsertable=False, yaw_rad=yaw)

    def report_failure(self, xy_m: np.ndarray, wrench: AveragedWrench | None = None) -> None:
        self._index += 1


def _BeliefPoints(policy: AdaptationPolicy) -> np.ndarray:
    """(N, 2) board-plane offsets from policy.belief_points_m(), or none if it has no belief."""
    if not hasattr(policy, "belief_points_m"):
        return np.zeros((0, 2))
    return np.asarray(policy.belief_points_m(), float).reshape(-1, 2)


@dataclass
class FaultyPolicy:
    """Fault injection: wraps a policy and, on the proposal after `after_failures` failed
    attempts, raises ("raise") or takes longer than `delay_s` ("timeout")."""

    policy: AdaptationPolicy
    mode: str
    after_failures: int
    delay_s: float
    _failures: int = 0

    def reset(self, seed: int) -> None:
        self._failures = 0
        self.policy.reset(seed)

    def propose(self) -> Proposal:
        if self._failures >= self.after_failures:
            if self.mode == "raise":
                raise RuntimeError("injected policy fault")
            if self.mode == "timeout":
                time.sleep(self.delay_s)
        return self.policy.propose()

    def report_failure(self, xy_m: np.ndarray, wrench: AveragedWrench | None = None) -> None:
        self._failures += 1
        self.policy.report_failure(xy_m, wrench)

    def belief_points_m(self) -> np.ndarray:
        """The wrapped policy's belief, so a fault-injected run still draws it."""
        return _BeliefPoints(self.policy)


@dataclass
class _PolicyState:
    """Never mutated (an update builds a new one around a copied policy), so a Context clone
    may share it: copying the policy's sample set at every poll would dominate the run time."""

    policy: AdaptationPolicy
    message: ProposalMessage
    success_reported: bool = False  # the policy has been told of this episode's insertion

    def __deepcopy__(self, memo: dict[int, Any]) -> "_PolicyState":
        return self


class AdaptationPolicySystem(LeafSystem):
    """Wraps an AdaptationPolicy: inputs `failed_attempt` and `inserted` (optional: left
    unconnected, no success is reported), outputs `proposal` and `belief` (from state)."""

    def __init__(self, policy: AdaptationPolicy, seed: int, period_s: float = 0.005, timeout_s: float = 5.0):
        super().__init__()
        self._seed = seed
        self._timeout_s = timeout_s
        self.DeclareAbstractInputPort("failed_attempt", AbstractValue.Make(FailedAttempt()))
        self._inserted = self.DeclareAbstractInputPort("inserted", AbstractValue.Make(InsertedAttempt()))
        self._state = self.DeclareAbstractState(AbstractValue.Make(_PolicyState(policy, ProposalMessage())))
        self.DeclareAbstractOutputPort(
            "proposal",
            lambda: AbstractValue.Make(ProposalMessage()),
            lambda context, output: output.set_value(context.get_abstract_state(self._state).get_value().message),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        # For viewers: the policy's belief as (N, 2) board-plane offsets (empty if it has none).
        self.DeclareAbstractOutputPort(
            "belief",
            lambda: AbstractValue.Make(np.zeros((0, 2))),
            lambda context, output: output.set_value(_BeliefPoints(context.get_abstract_state(self._state).get_value().policy)),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)

    def _initialize(self, context: Any, state: Any) -> None:
        current: _PolicyState = context.get_abstract_state(self._state).get_value()
        policy = copy.deepcopy(current.policy)

        def reset_and_propose() -> Proposal:
            policy.reset(self._seed)
            return policy.propose()

        message = self._call(reset_and_propose, 0, 0)
        state.get_mutable_abstract_state(self._state).set_value(_PolicyState(policy, message))

    def policy(self, context: Any) -> AdaptationPolicy:
        """The policy as of this context (after the episode: with what it learned, e.g. PIM's
        online Σ); pass it to the next episode's diagram to carry that over. Not to be
        mutated while the context is in use."""
        state: _PolicyState = context.get_abstract_state(self._state).get_value()
        return state.policy

    def success_pending(self, context: Any) -> bool:
        """Whether SIA reports an insertion that the policy has not been told of yet."""
        state: _PolicyState = context.get_abstract_state(self._state).get_value()
        if state.success_reported or not self._inserted.HasValue(context):
            return False
        return bool(self._inserted.Eval(context).inserted)

    def _update(self, context: Any, state: Any) -> None:
        current: _PolicyState = context.get_abstract_state(self._state).get_value()
        if self.success_pending(context):
            self._report_success(current, np.asarray(self._inserted.Eval(context).xy_m, float), state)
            return
        report: FailedAttempt = self.get_input_port(0).Eval(context)
        if report.failures <= current.message.failures_seen or current.message.fault or not report.complete:
            return
        policy = copy.deepcopy(current.policy)
        xy = report.pose()
        wrench = report.averaged_wrench()

        def report_and_propose() -> Proposal:
            policy.report_failure(xy, wrench)
            return policy.propose()

        message = self._call(
            report_and_propose,
            current.message.proposal_id + 1,
            report.failures,
        )
        state.get_mutable_abstract_state(self._state).set_value(_PolicyState(policy, message))

    def _report_success(self, current: _PolicyState, xy_m: np.ndarray, state: Any) -> None:
        """Tells a copy of the policy (if it listens: report_success) where the part went in.
        SIA has ended the episode, so a policy that raises only leaves a fault in the message."""
        policy, message = copy.deepcopy(current.policy), current.message
        report_success = getattr(policy, "report_success", None)
        if report_success is not None:
            try:
                report_success(xy_m.copy())
            except Exception as e:
                policy = current.policy
                message = dataclasses.replace(message, fault=f"policy raised {type(e).__name__} on success: {e}")
        state.get_mutable_abstract_state(self._state).set_value(_PolicyState(policy, message, success_reported=True))

    def _call(self, propose: Callable[[], Proposal], proposal_id: int, failures_seen: int) -> ProposalMessage:
        start = time.perf_counter()
        try:
            proposal = propose()
            xy = np.asarray(proposal.xy_m, float).reshape(2)
            yaw = float(getattr(proposal, "yaw_rad", 0.0))
            finite = np.all(np.isfinite(xy)) and math.isfinite(yaw)
            fault = "" if finite else f"policy proposed a non-finite pose {[*xy.tolist(), yaw]}"
            if finite and abs(yaw) > MAX_YAW_RAD:
                fault = f"policy proposed a yaw of {yaw:.4g} rad (at most {MAX_YAW_RAD} rad from the perceived board)"
        except Exception as e:  # a policy bug must end in a safe stop, not a crash
            proposal, xy, yaw, fault = None, np.zeros(2), 0.0, f"policy raised {type(e).__name__}: {e}"
        compute_s = time.perf_counter() - start
        if not fault and compute_s > self._timeout_s:
            fault = f"policy timed out ({compute_s:.3f} s > {self._timeout_s} s)"
        return ProposalMessage(
            proposal_id=proposal_id,
            failures_seen=failures_seen,
            xy_m=xy,
            success_probability=float(proposal.success_probability) if proposal else float("nan"),
            uninsertable=bool(proposal.uninsertable) if proposal else False,
            fault=fault,
            yaw_rad=yaw if not fault else 0.0,
            compute_s=compute_s,
        )
