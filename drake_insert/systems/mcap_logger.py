"""Records an insertion diagram's run into an MCAP episode log (mcap_log.EpisodeLogWriter)
while the Simulator runs it.

The sampled signals (tared wrench, contact force, joint state) come from the diagram's
VectorLogSinks, the C++ sinks whose samples the report's metrics are computed from, so the
log holds exactly those samples; a Python event of its own at the 500 Hz log rate would
cost more than the 5 % of an episode's time that logging may take (docs/LOGS.md). The
recorder is called from the Simulator's monitor with the root context (`Record`, at every
step, cheap between ticks) and every `tick_period_s` of diagram time (McapLogConfig, the
scenario's `log:` section) it
- writes SIA's goal and the policy's proposal when they changed (stamped when seen, so
  up to a tick late), and each SIA mode change at the time SIA made it (SIA's timeline);
- and, every `flush_period_s`, the new sink samples: the tared wrench and the contact
  force whenever they changed (both are sampled signals: the F/T rate, the plant step), the
  joint state and the tool pose (its forward kinematics) every `joint_state_period_s`;
  then the writer flushes them to the file.
`Finish` writes what is left once the simulation has stopped.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context

from drake_insert.common.validation import Check
from drake_insert.systems.mcap_log import (
    SENSOR_FRAME,
    TOPIC_CONTACT_FORCE,
    TOPIC_POLICY_EVENT,
    TOPIC_PROPOSAL,
    TOPIC_SIA_GOAL,
    TOPIC_SIA_MODE,
    TOPIC_TARED_WRENCH,
    TOPIC_TOOL_POSE,
    WORLD_FRAME,
    EpisodeLogWriter,
)
from drake_insert.systems.occt.messages import CartesianGoal
from drake_insert.systems.policy import ProposalMessage
from drake_insert.systems.sia import CellFrame, EpisodeStats, Mode


@dataclass
class McapLogConfig:
    """The MCAP episode log (`--log`): how often the recorder looks at the running diagram."""

    tick_period_s: float = 0.05  # SIA's goal, the policy's proposal and SIA's mode changes
    joint_state_period_s: float = 0.02  # /joint_states and /tool_pose
    flush_period_s: float = 0.5  # the file gets the new messages (readable after a crash) this often

    def Validate(self, path: str = "log") -> None:
        for name in ("tick_period_s", "joint_state_period_s", "flush_period_s"):
            Check(getattr(self, name) > 0, f"{path}.{name}", getattr(self, name), "> 0 (s of diagram time)")


def _Quaternion(R: RotationMatrix) -> tuple[float, float, float, float]:
    q = R.ToQuaternion()
    return q.w(), q.x(), q.y(), q.z()


class _SinkCursor:
    """The samples a VectorLogSink added since the last read (its log's arrays are views
    into the log, so a read copies only the new columns)."""

    def __init__(self, sink: Any) -> None:
        self._sink = sink
        self._read = 0

    def New(self, root_context: Context) -> tuple[np.ndarray, np.ndarray]:
        log = self._sink.FindLog(root_context)
        n = log.num_samples()
        times, data = log.sample_times()[self._read : n].copy(), log.data()[:, self._read : n].T.copy()
        self._read = n
        return times, data


class McapRecorder:
    """See the module. sinks: the diagram's VectorLogSinks of `tared_wrench`,
    `contact_force_W` and `measured_joint_state`; sia, policy: its subsystems (their
    `goal`/`episode` and `proposal` outputs are read at each tick); tool_pose(q) -> X_WS:
    the forward kinematics the station's `tool_pose` output computes, applied to the
    logged joint samples."""

    def __init__(
        self,
        writer: EpisodeLogWriter,
        sinks: dict[str, Any],
        sia: Any,
        policy: Any,
        cell: CellFrame,
        R_WS: RotationMatrix,
        tool_pose: Callable[[np.ndarray], RigidTransform],
        config: McapLogConfig | None = None,
    ) -> None:
        config = config or McapLogConfig()
        self.writer = writer
        self._cursors = {name: _SinkCursor(sinks[name]) for name in ("tared_wrench", "contact_force_W", "measured_joint_state")}
        self._sia, self._policy = sia, policy
        self._tool_pose = tool_pose
        self._cell = cell
        self._R_WS = R_WS
        self._q_WS = _Quaternion(R_WS)
        self._tick_period_s = config.tick_period_s
        self._joint_state_period_s = config.joint_state_period_s
        self._flush_period_s = config.flush_period_s
        self._next_tick_s = 0.0
        self._next_flush_s = config.flush_period_s
        self._next_joint_state_s = 0.0
        self._goal_id: int | None = None
        self._proposal_id: int | None = None
        self._modes_written = 0
        self._last_sample: dict[str, np.ndarray] = {}  # per sink, its last sample seen
        self._root: Context | None = None
        self._port_contexts: tuple[tuple[Any, Context], ...] = ()

    def Record(self, root_context: Context) -> None:
        """Call after every Simulator step (from its monitor)."""
        t = root_context.get_time()
        if t < self._next_tick_s or self.writer.closed:
            return
        self._tick(root_context, t)
        self._next_tick_s = t + self._tick_period_s
        if t >= self._next_flush_s:
            self._drain(root_context)
            self.writer.flush()
            self._next_flush_s = t + self._flush_period_s

    def Finish(self, root_context: Context) -> None:
        """Writes everything not yet written, at the context's time (the writer stays open
        for the report: EpisodeLogWriter.close)."""
        if self.writer.closed:
            return
        self._tick(root_context, root_context.get_time())
        self._drain(root_context)
        self.writer.flush()

    def Close(self, root_context: Context, report: dict[str, Any] | None = None, error: str = "") -> None:
        """Finish, then close the log with the report (or the error that ended the run);
        the file is closed even if Finish fails."""
        try:
            self.Finish(root_context)
        finally:
            self.writer.close(report, error)

    def _ports(self, root_context: Context) -> tuple[tuple[Any, Context], ...]:
        """(port, subsystem context) of goal, proposal and episode; the subsystem contexts
        live as long as the root context, so they are looked up once."""
        if self._root is not root_context:
            self._root = root_context
            sia, policy = self._sia.GetMyContextFromRoot(root_context), self._policy.GetMyContextFromRoot(root_context)
            self._port_contexts = (
                (self._sia.GetOutputPort("goal"), sia),
                (self._policy.GetOutputPort("proposal"), policy),
                (self._sia.GetOutputPort("episode"), sia),
            )
        return self._port_contexts

    def _tick(self, root_context: Context, t: float) -> None:
        w = self.writer
        (goal_port, sia), (proposal_port, policy), (episode, _) = self._ports(root_context)
        goal: CartesianGoal = goal_port.Eval(sia)
        if goal.goal_id != self._goal_id:
            self._goal_id = goal.goal_id
            w.pose(TOPIC_SIA_GOAL, t, np.asarray(goal.p_WS_m).tolist(), self._q_WS)
        proposal: ProposalMessage = proposal_port.Eval(policy)
        if proposal.proposal_id != self._proposal_id and proposal.proposal_id >= 0:
            self._proposal_id = proposal.proposal_id
            if proposal.fault:
                w.text(TOPIC_POLICY_EVENT, t, f"proposal {proposal.proposal_id}: fault: {proposal.fault}")
            elif proposal.uninsertable:
                w.text(TOPIC_POLICY_EVENT, t, f"proposal {proposal.proposal_id}: give up after {proposal.failures_seen} failures")
            else:
                q_WS = self._q_WS
                if proposal.yaw_rad != 0.0:  # the proposal turns the socket about z_S
                    q_WS = _Quaternion(self._R_WS.multiply(RotationMatrix.MakeZRotation(proposal.yaw_rad)))
                w.pose(TOPIC_PROPOSAL, t, self._cell.insertion_pose(proposal.xy_m).tolist(), q_WS)
        stats: EpisodeStats = episode.Eval(sia)
        for t_mode, mode in stats.timeline[self._modes_written :]:
            name = Mode(mode).name
            w.text(TOPIC_SIA_MODE, t_mode, f"{name}: {stats.reason}" if Mode(mode) == Mode.FAILED and stats.reason else name)
        self._modes_written = len(stats.timeline)

    def _drain(self, root_context: Context) -> None:
        w = self.writer
        for sink, topic, frame in (
            ("tared_wrench", TOPIC_TARED_WRENCH, SENSOR_FRAME),
            ("contact_force_W", TOPIC_CONTACT_FORCE, WORLD_FRAME),
        ):
            times, samples = self._cursors[sink].New(root_context)
            if not len(times):
                continue
            if samples.shape[1] == 3:  # a force: no torque
                samples = np.hstack([samples, np.zeros((len(samples), 3))])
            changed = _Changed(samples, self._last_sample.get(sink))
            self._last_sample[sink] = samples[-1]
            w.wrenches(topic, frame, times[changed].tolist(), samples[changed].tolist())
        times, states = self._cursors["measured_joint_state"].New(root_context)
        for t, x in zip(times.tolist(), states, strict=True):
            if t >= self._next_joint_state_s - 1e-9:
                w.joint_state(t, x[:6].tolist(), x[6:].tolist())
                X_WS = self._tool_pose(x[:6])
                w.pose(TOPIC_TOOL_POSE, t, X_WS.translation().tolist(), _Quaternion(X_WS.rotation()))
                self._next_joint_state_s = t + self._joint_state_period_s


def _Changed(samples: np.ndarray, last: np.ndarray | None) -> np.ndarray:
    """Which rows of samples (n, m) differ from the row before them (the first: from
    `last`, the previous drain's last row; every row if None)."""
    previous = np.vstack([last if last is not None else np.full(samples.shape[1], np.nan), samples[:-1]])
    changed: np.ndarray = np.any(samples != previous, axis=1)
    return changed
