"""Episode logs in MCAP with ROS 2 messages (Foxglove, rosbag2 and the mcap tools open them).

`EpisodeLogWriter` is the pure writer (no Drake): one method per logged message, times in
seconds of diagram time. Messages are queued and `flush()` encodes them, closes the chunk in
progress and flushes the file, so a crash leaves a file that `ReadLog` reads up to the last
flush; `close(report)` adds the episode report (JSON attachment and a metadata
record) and the MCAP summary. `SummarizeLog` rebuilds topics, counts, duration, peak force
and the SIA timeline from a log alone.
"""

import json
import struct
import time
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, SchemaEncoding

from drake_insert.systems import ros2_messages as ros2
from drake_insert.systems.mcap_file import McapFileWriter, McapMessage

TOPIC_JOINT_STATE = "/joint_states"
TOPIC_TARED_WRENCH = "/ft_sensor/tared_wrench"  # the tared F/T reading, sensor frame
TOPIC_CONTACT_FORCE = "/station/contact_force"  # pin-board force on the socket, world frame
TOPIC_TOOL_POSE = "/tool_pose"  # X_WS from the measured joints
TOPIC_SIA_GOAL = "/sia/goal"
TOPIC_SIA_MODE = "/sia/mode"
TOPIC_PROPOSAL = "/policy/proposal"
TOPIC_POLICY_EVENT = "/policy/event"  # give-ups and faults, which a pose cannot carry
MCAP_MAGIC = b"\x89MCAP0\r\n"
REPORT_ATTACHMENT = "episode_report.json"
REPORT_METADATA = "episode"
WORLD_FRAME = "world"
SENSOR_FRAME = "ft_sensor"


def _JsonDefault(value: object) -> object:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


# A queued message: channel, time (s), encoder (None: a string), numbers or text, wall ns.
_Pending = tuple[int, float, Callable[..., bytes] | None, tuple[float, ...] | str, int]


class EpisodeLogWriter:
    """Writes one episode's ROS 2 messages to an MCAP file as they come (see the module).
    log times (and header stamps) are diagram time; publish times are the wall clock when
    wall_clock is set (a robot run), else the diagram time."""

    def __init__(
        self,
        path: str | Path,
        joint_names: Sequence[str],
        wall_clock: bool = False,
        chunk_size: int = 1 << 20,
    ) -> None:
        self.path = Path(path)
        self._file = open(self.path, "wb")  # noqa: SIM115 (open until close(); written as the episode runs)
        self._wall_clock = wall_clock
        self._writer = McapFileWriter(self._file, chunk_size=chunk_size)
        self._writer.start(profile="ros2", library="drake_insert")
        self._schemas = {
            name: self._writer.register_schema(name, SchemaEncoding.ROS2, ros2.SchemaText(name).encode())
            for name in ros2.SCHEMA_NAMES
        }
        self._channels: dict[str, int] = {}
        self._last_s: dict[int, float] = {}
        self._joint_state = ros2.JointStateLayout(WORLD_FRAME, list(joint_names))
        self._wrench = {frame: ros2.WrenchStampedLayout(frame) for frame in (WORLD_FRAME, SENSOR_FRAME)}
        self._pose = ros2.PoseStampedLayout(WORLD_FRAME)
        self._pending: list[_Pending] = []
        self._closed = False

    @property
    def closed(self) -> bool:
        return self._closed

    def _channel(self, topic: str, schema_name: str) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._writer.register_channel(topic, MessageEncoding.CDR, self._schemas[schema_name])
            self._channels[topic] = channel
        return channel

    def _add(
        self, topic: str, schema_name: str, t_s: float, encode: Callable[..., bytes] | None, numbers: tuple[float, ...] | str
    ) -> None:
        """Queues a message; flush() encodes and writes the queue in one go."""
        channel = self._channel(topic, schema_name)
        if t_s < self._last_s.get(channel, 0.0):
            raise ValueError(f"{topic}: time {t_s} s is before the topic's last message")
        self._last_s[channel] = t_s
        self._pending.append((channel, t_s, encode, numbers, time.time_ns() if self._wall_clock else 0))

    def joint_state(self, t_s: float, q: Sequence[float], v: Sequence[float]) -> None:
        self._add(TOPIC_JOINT_STATE, ros2.JOINT_STATE, t_s, self._joint_state.encode, (*q, *v))

    def wrench(self, topic: str, t_s: float, frame_id: str, force_N: Sequence[float], torque_Nm: Sequence[float]) -> None:
        self._add(topic, ros2.WRENCH_STAMPED, t_s, self._wrench[frame_id].encode, (*force_N, *torque_Nm))

    def wrenches(self, topic: str, frame_id: str, times_s: Sequence[float], wrenches: Sequence[Sequence[float]]) -> None:
        """Many WrenchStamped at once: times (n,) in order, rows [f; tau] (n, 6)."""
        if not len(times_s):
            return
        channel = self._channel(topic, ros2.WRENCH_STAMPED)
        if times_s[0] < self._last_s.get(channel, 0.0) or any(b < a for a, b in zip(times_s, times_s[1:])):
            raise ValueError(f"{topic}: times are not in order after the topic's last message")
        self._last_s[channel] = times_s[-1]
        encode = self._wrench[frame_id].encode
        wall_ns = time.time_ns() if self._wall_clock else 0
        self._pending.extend((channel, t, encode, tuple(w), wall_ns) for t, w in zip(times_s, wrenches, strict=True))

    def pose(self, topic: str, t_s: float, p_m: Sequence[float], quaternion_wxyz: Sequence[float]) -> None:
        """A PoseStamped in the world frame (quaternion given w first, as Drake's)."""
        w, x, y, z = quaternion_wxyz
        self._add(topic, ros2.POSE_STAMPED, t_s, self._pose.encode, (*p_m, x, y, z, w))

    def text(self, topic: str, t_s: float, text: str) -> None:
        self._add(topic, ros2.STRING, t_s, None, text)

    def flush(self) -> None:
        """Encodes and writes every queued message, then flushes the file."""
        encode_string = ros2.EncodeString

        def Records() -> Iterator[McapMessage]:
            for channel, t_s, encode, numbers, wall_ns in self._pending:
                log_ns = round(t_s * 1e9)
                if encode is None:
                    assert isinstance(numbers, str)
                    data = encode_string(numbers)
                else:
                    sec, nanosec = divmod(log_ns, 1_000_000_000)
                    data = encode(sec, nanosec, *numbers)
                yield channel, log_ns, wall_ns or log_ns, data

        self._writer.add_messages(Records())
        self._pending.clear()
        self._writer.flush()

    def close(self, report: dict[str, Any] | None = None, error: str = "") -> None:
        """Adds the report (JSON attachment + metadata of its scalar entries) or the error
        that ended the episode, then the MCAP summary; closes the file. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
            metadata = {"outcome": "error", "error": error} if error else {}
            if report is not None:
                data = json.dumps(report, indent=1, default=_JsonDefault).encode()
                t_ns = round(max(self._last_s.values(), default=0.0) * 1e9)
                self._writer.add_attachment(t_ns, t_ns, REPORT_ATTACHMENT, "application/json", data)
                metadata.update(
                    {
                        k: (f"{v:.9g}" if isinstance(v, float) else str(v))
                        for k, v in report.items()
                        if not isinstance(v, (dict, list))
                    }
                )
            if metadata:
                self._writer.add_metadata(REPORT_METADATA, metadata)
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self) -> "EpisodeLogWriter":
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None, traceback: object) -> None:
        self.close(error=f"{kind.__name__}: {value}" if kind else "")


@dataclass
class LogContents:
    """What a log holds: decoded messages per topic [(t_s, message)], schema name per topic,
    the report (None if the episode did not finish), the metadata, and whether the file
    ended early (a crash: no summary, possibly a partial last record)."""

    messages: dict[str, list[tuple[float, Any]]] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    report: dict[str, Any] | None = None
    metadata: dict[str, str] = field(default_factory=dict)
    truncated: bool = False


def ReadLog(path: str | Path, topics: Collection[str] | None = None) -> LogContents:
    """Reads a log from its start, decoding every message with mcap-ros2-support; a file
    cut short (the process died mid-episode) is read up to its last complete record."""
    from mcap_ros2.decoder import DecoderFactory

    decoders = DecoderFactory()
    out = LogContents()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decode_by_channel: dict[int, Callable[[bytes], Any]] = {}
    ended = False
    with open(path, "rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ValueError(f"{path}: not an MCAP file (no MCAP magic at its start)")
        stream.seek(0)
        records = StreamReader(stream, skip_magic=False).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except (McapError, struct.error):  # a record cut short by a crash: the log ends here
                break
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                out.schemas[record.topic] = schemas[record.schema_id].name
                out.messages.setdefault(record.topic, [])
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                if topics is not None and channel.topic not in topics:
                    continue
                decode = decode_by_channel.get(channel.id)
                if decode is None:
                    found = decoders.decoder_for(channel.message_encoding, schemas[channel.schema_id])
                    if found is None:
                        raise ValueError(f"{path}: {channel.topic}: no ROS 2 decoder for its schema")
                    decode = decode_by_channel[channel.id] = found
                out.messages[channel.topic].append((record.log_time * 1e-9, decode(record.data)))
            elif isinstance(record, Attachment) and record.name == REPORT_ATTACHMENT:
                out.report = json.loads(record.data)
            elif isinstance(record, Metadata) and record.name == REPORT_METADATA:
                out.metadata = dict(record.metadata)
            elif isinstance(record, Footer):
                ended = True
    out.truncated = not ended
    return out


def _Norms(messages: list[tuple[float, Any]], key: str) -> np.ndarray:
    return np.array(
        [np.linalg.norm([getattr(m.wrench, key).x, getattr(m.wrench, key).y, getattr(m.wrench, key).z]) for _, m in messages]
    )


def SummarizeLog(path: str | Path) -> dict[str, Any]:
    """Topics (schema, count, rate), duration, peak forces and the SIA timeline, from the
    log alone (the report, when the episode finished, only for its outcome)."""
    log = ReadLog(path)
    all_times = [t for messages in log.messages.values() for t, _ in messages]
    start_s, end_s = (min(all_times), max(all_times)) if all_times else (0.0, 0.0)
    topics = {}
    for topic, messages in sorted(log.messages.items()):
        times = np.array([t for t, _ in messages])
        topics[topic] = {
            "schema": log.schemas[topic],
            "messages": len(messages),
            "rate_hz": (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else 0.0,
        }
    contact = _Norms(log.messages.get(TOPIC_CONTACT_FORCE, []), "force")
    tared = _Norms(log.messages.get(TOPIC_TARED_WRENCH, []), "force")
    timeline = [(t, m.data) for t, m in log.messages.get(TOPIC_SIA_MODE, [])]
    return {
        "file": str(path),
        "complete": not log.truncated,
        "duration_s": end_s - start_s,
        "start_s": start_s,
        "end_s": end_s,
        "topics": topics,
        "peak_contact_force_N": float(contact.max()) if len(contact) else float("nan"),
        "peak_tared_force_N": float(tared.max()) if len(tared) else float("nan"),
        "sia_timeline": timeline,
        "outcome": log.metadata.get("outcome", "unknown (no report: the episode did not finish)"),
        "reason": log.metadata.get("reason", ""),
    }


def FormatLogSummary(summary: dict[str, Any]) -> str:
    """The summary as text (`drake-insert log summary`)."""
    lines = [
        f"file        {summary['file']}" + ("" if summary["complete"] else "  (cut short: read up to the last complete record)"),
        f"duration    {summary['duration_s']:.3f} s  ({summary['start_s']:.3f} .. {summary['end_s']:.3f} s diagram time)",
        f"outcome     {summary['outcome']}" + (f" ({summary['reason']})" if summary["reason"] else ""),
        f"peak force  {summary['peak_contact_force_N']:.4g} N contact (world), {summary['peak_tared_force_N']:.4g} N tared F/T",
        "topics",
    ]
    width = max((len(t) for t in summary["topics"]), default=0)
    for topic, info in summary["topics"].items():
        lines.append(f"  {topic:<{width}}  {info['schema']:<34} {info['messages']:>7} msgs  {info['rate_hz']:8.1f} Hz mean")
    lines.append("SIA timeline")
    lines += [f"  {t:9.3f} s  {mode}" for t, mode in summary["sia_timeline"]]
    return "\n".join(lines)
