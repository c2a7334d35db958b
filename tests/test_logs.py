"""MCAP episode logs: the ROS 2 encoders against mcap-ros2-support's, the writer's round
trip and crash behaviour, and a real fast-cell episode read back with mcap's own reader."""

import json
import shutil

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from drake_insert.cell.components import ComponentInstance
from drake_insert.cell.models import JOINT_NAMES
from drake_insert.cli import main
from drake_insert.episode.run import RunEpisode
from drake_insert.scenario import FAST_SCENARIO, LoadScenario
from drake_insert.systems import mcap_log
from drake_insert.systems import ros2_messages as ros2
from drake_insert.systems.mcap_log import EpisodeLogWriter, ReadLog, SummarizeLog
from drake_insert.systems.pim.api import Proposal
from drake_insert.systems.policy import ScriptedPolicy
from tests.conftest import CLEAN


def _Header(sec, nanosec, frame_id):
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


def _Encoder(schema_name):
    return serialize_dynamic(schema_name, ros2.SchemaText(schema_name))[schema_name]


def test_fixed_layout_encoders_match_mcap_ros2_byte_for_byte():
    q, v = [0.1, -1.2, 2.3, -0.4, 1.5, 3.1], [0.0, 0.01, -0.02, 0.3, 0.0, -4.0]
    joint = _Encoder(ros2.JOINT_STATE)(
        {"header": _Header(7, 5, "world"), "name": list(JOINT_NAMES), "position": q, "velocity": v, "effort": []}
    )
    assert ros2.JointStateLayout("world", JOINT_NAMES).encode(7, 5, *q, *v) == joint
    wrench = _Encoder(ros2.WRENCH_STAMPED)(
        {
            "header": _Header(1, 999_999_999, "ft_sensor"),
            "wrench": {"force": {"x": 1.5, "y": -2.0, "z": 3.25}, "torque": {"x": 0.1, "y": 0.2, "z": -0.3}},
        }
    )
    assert ros2.WrenchStampedLayout("ft_sensor").encode(1, 999_999_999, 1.5, -2.0, 3.25, 0.1, 0.2, -0.3) == wrench
    pose = _Encoder(ros2.POSE_STAMPED)(
        {
            "header": _Header(0, 2_000_000, "w"),  # a frame id whose length leaves the doubles to realign
            "pose": {"position": {"x": 0.6, "y": 0.2, "z": 0.1}, "orientation": {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}},
        }
    )
    assert ros2.PoseStampedLayout("w").encode(0, 2_000_000, 0.6, 0.2, 0.1, 1.0, 0.0, 0.0, 0.0) == pose
    assert ros2.EncodeString("FAILED: max_failures") == _Encoder(ros2.STRING)({"data": "FAILED: max_failures"})
    with pytest.raises(ValueError, match="numbers: 2 given; the layout takes 8"):
        ros2.WrenchStampedLayout("ft_sensor").encode(1, 2)


def _WriteSome(path, flushed=10, pending=5):
    writer = EpisodeLogWriter(path, JOINT_NAMES)
    for i in range(flushed + pending):
        if i == flushed:
            writer.flush()
        t = 0.002 * i
        writer.wrench(mcap_log.TOPIC_TARED_WRENCH, t, mcap_log.SENSOR_FRAME, [0.0, 0.0, -float(i)], [0.0, 0.0, 0.0])
        writer.joint_state(t, [0.1 * i] * 6, [0.0] * 6)
    writer.text(mcap_log.TOPIC_SIA_MODE, 0.0, "INIT")
    return writer


def test_writer_round_trip_with_the_report(tmp_path):
    path = tmp_path / "log.mcap"
    writer = _WriteSome(path)
    writer.close({"success": True, "max_contact_force_N": 4.5, "attempted_xy_m": [np.zeros(2)]})
    log = ReadLog(path)
    assert not log.truncated
    assert log.schemas == {
        mcap_log.TOPIC_TARED_WRENCH: ros2.WRENCH_STAMPED,
        mcap_log.TOPIC_JOINT_STATE: ros2.JOINT_STATE,
        mcap_log.TOPIC_SIA_MODE: ros2.STRING,
    }
    wrenches = log.messages[mcap_log.TOPIC_TARED_WRENCH]
    assert [m.wrench.force.z for _, m in wrenches] == [-float(i) for i in range(15)]
    assert wrenches[-1][0] == pytest.approx(0.028) and wrenches[-1][1].header.frame_id == "ft_sensor"
    joints = log.messages[mcap_log.TOPIC_JOINT_STATE]
    assert list(joints[3][1].name) == list(JOINT_NAMES) and joints[3][1].position[0] == pytest.approx(0.3)
    assert log.report == {"success": True, "max_contact_force_N": 4.5, "attempted_xy_m": [[0.0, 0.0]]}
    assert log.metadata == {"success": "True", "max_contact_force_N": "4.5"}


def test_a_crash_leaves_the_flushed_messages_readable(tmp_path):
    """The process dies after a flush (a copy of the file, never closed, is what it leaves):
    the flushed messages read back, the queued ones are lost, and the file says so."""
    path, crashed = tmp_path / "log.mcap", tmp_path / "crashed.mcap"
    writer = _WriteSome(path, flushed=10, pending=5)
    shutil.copy(path, crashed)
    log = ReadLog(crashed)
    assert log.truncated and log.report is None
    assert len(log.messages[mcap_log.TOPIC_TARED_WRENCH]) == 10
    # Cut inside the next chunk (the process died while writing it): the first still reads.
    flushed_bytes = path.stat().st_size
    writer.flush()
    data = path.read_bytes()
    crashed.write_bytes(data[: (flushed_bytes + len(data)) // 2])
    log = ReadLog(crashed)
    assert log.truncated and len(log.messages[mcap_log.TOPIC_TARED_WRENCH]) == 10
    writer.close()
    assert len(ReadLog(path).messages[mcap_log.TOPIC_TARED_WRENCH]) == 15


def test_a_message_out_of_order_in_a_topic_is_refused(tmp_path):
    with EpisodeLogWriter(tmp_path / "log.mcap", JOINT_NAMES) as writer:
        writer.text(mcap_log.TOPIC_SIA_MODE, 1.0, "ALIGN")
        with pytest.raises(ValueError, match=r"/sia/mode: time 0\.5 s is before the topic's last message"):
            writer.text(mcap_log.TOPIC_SIA_MODE, 0.5, "INIT")


def _CollisionEpisode(tmp_path, policy=None):
    """The fast cell 0.4 mm off in x; the second scripted offset inserts after one collision."""
    scenario = LoadScenario(FAST_SCENARIO, CLEAN)
    n = scenario.component.num_pins
    instance = ComponentInstance(pin_offsets_m=np.zeros((n, 2)), perception_error_m=np.array([0.0004, 0.0]))
    policy = policy or ScriptedPolicy([[0.0, 0.0], [-0.0004, 0.0]])
    path = tmp_path / "episode.mcap"
    return RunEpisode(scenario, policy=policy, instance=instance, log_path=path), path


@pytest.mark.slow
def test_a_fast_cell_episode_log_decodes_with_mcaps_reader_and_matches_the_report(tmp_path, capsys):
    result, path = _CollisionEpisode(tmp_path)
    report = result.report
    assert report["collisions"] == 1 and report["success"]
    schemas, times, decoded = {}, {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, ros_msg in reader.iter_decoded_messages(log_time_order=False):
            schemas[channel.topic] = schema.name
            times.setdefault(channel.topic, []).append(message.log_time)
            decoded.setdefault(channel.topic, []).append(ros_msg)
            stamp = ros_msg.header.stamp if hasattr(ros_msg, "header") else None
            if stamp is not None:
                assert stamp.sec * 1_000_000_000 + stamp.nanosec == message.log_time
        attachments = list(reader.iter_attachments())
    assert schemas == {
        "/joint_states": "sensor_msgs/msg/JointState",
        "/ft_sensor/tared_wrench": "geometry_msgs/msg/WrenchStamped",
        "/station/contact_force": "geometry_msgs/msg/WrenchStamped",
        "/tool_pose": "geometry_msgs/msg/PoseStamped",
        "/sia/goal": "geometry_msgs/msg/PoseStamped",
        "/policy/proposal": "geometry_msgs/msg/PoseStamped",
        "/sia/mode": "std_msgs/msg/String",
    }
    for topic, stamps in times.items():
        assert np.all(np.diff(stamps) >= 0), topic
    # The contact force: the report's own samples (those that changed), so the same peak.
    forces = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in decoded["/station/contact_force"]])
    assert np.linalg.norm(forces, axis=1).max() == report["max_contact_force_N"]
    sample = np.searchsorted(result.times_s, np.array(times["/station/contact_force"]) * 1e-9 - 1e-9)
    np.testing.assert_array_equal(forces, result.contact_force_W[sample])
    # The tared wrench saw the collision (> 2 N) in the sensor frame.
    tared = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in decoded["/ft_sensor/tared_wrench"]])
    assert np.linalg.norm(tared, axis=1).max() > 2.0
    assert decoded["/ft_sensor/tared_wrench"][0].header.frame_id == "ft_sensor"
    # Mode changes at the times SIA made them: the report's timeline.
    modes = [(t * 1e-9, m.data) for t, m in zip(times["/sia/mode"], decoded["/sia/mode"], strict=True)]
    assert [name for _, name in modes] == [name for _, name in report["timeline"]]
    np.testing.assert_allclose([t for t, _ in modes], [t for t, _ in report["timeline"]], atol=1e-9)
    assert len(decoded["/policy/proposal"]) == 2  # the first offset and the correction
    assert 1.0 / np.median(np.diff(times["/joint_states"]) * 1e-9) == pytest.approx(50.0)
    (attachment,) = attachments
    assert json.loads(attachment.data)["max_contact_force_N"] == report["max_contact_force_N"]
    # The summary from the log alone.
    summary = SummarizeLog(path)
    assert summary["complete"] and summary["outcome"] == "success"
    assert summary["peak_contact_force_N"] == report["max_contact_force_N"]
    assert summary["duration_s"] == pytest.approx(report["sim_time_s"], abs=0.02)
    assert main(["log", "summary", str(path)]) == 0
    printed = capsys.readouterr().out
    assert "/ft_sensor/tared_wrench" in printed and "SAFE" in printed and f"{report['max_contact_force_N']:.4g} N" in printed


def test_log_options_refuse_a_path_they_could_not_write_before_any_work(tmp_path, capsys):
    assert main(["simulate", "--log", str(tmp_path)]) == 2
    (tmp_path / "file.txt").write_text("x")
    assert main(["campaign", "--episodes", "1", "--log", str(tmp_path / "file.txt")]) == 2
    assert main(["log", "summary", str(tmp_path / "missing.mcap")]) == 2
    err = capsys.readouterr().err
    assert "--log: '" in err and "is a folder; expected a file path" in err
    assert "--log: '" in err and "is a file; expected a folder" in err
    assert "is not a file; expected an MCAP log" in err


class _InterruptedPolicy(ScriptedPolicy):
    """Ctrl-C while the policy proposes the second offset (KeyboardInterrupt is no
    Exception, so the policy system does not turn it into a fault: it ends the run)."""

    def propose(self) -> Proposal:
        if self._index >= 1:
            raise KeyboardInterrupt
        return super().propose()


@pytest.mark.slow
def test_an_interrupted_episode_leaves_a_closed_log_up_to_the_interrupt(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        _CollisionEpisode(tmp_path, _InterruptedPolicy([[0.0, 0.0], [-0.0004, 0.0]]))
    log = ReadLog(tmp_path / "episode.mcap")
    assert not log.truncated and log.report is None
    assert log.metadata["outcome"] == "error" and "KeyboardInterrupt" in log.metadata["error"]
    modes = [m.data for _, m in log.messages["/sia/mode"]]
    assert modes[:4] == ["INIT", "ALIGN", "INSERT", "SAFE"]  # up to the collision that asked for a new offset
    assert max(t for t, _ in log.messages["/joint_states"]) > 1.0


def test_the_lean_mcap_writer_writes_mcaps_own_file_byte_for_byte():
    """systems/mcap_file.McapFileWriter (messages packed in batches) against mcap's Writer
    on the same records: schemas, channels, messages over three flushes, an attachment,
    metadata and the summary give the same bytes; mcap's seeking reader checks the CRCs."""
    import io

    from mcap.reader import SeekingReader
    from mcap.writer import CompressionType, Writer

    from drake_insert.systems.mcap_file import McapFileWriter

    rng = np.random.default_rng(0)
    batches = [
        [
            (1 + int(rng.integers(2)), int(t), int(t) + 7, rng.bytes(int(rng.integers(1, 90))))
            for t in np.sort(rng.integers(0, 10**9, 400))
        ]
        for _ in range(3)
    ]
    ours, theirs = io.BytesIO(), io.BytesIO()
    lean, reference = McapFileWriter(ours, chunk_size=4000), Writer(theirs, chunk_size=4000, compression=CompressionType.ZSTD)
    for writer in (lean, reference):
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        for topic in ("/a", "/b"):
            writer.register_channel(topic, "cdr", schema)
    for batch in batches:
        lean.add_messages(batch)
        lean.flush()
        for channel, log_ns, publish_ns, data in batch:
            reference.add_message(channel, log_time=log_ns, data=data, publish_time=publish_ns)
        reference.flush()
    for writer in (lean, reference):
        writer.add_attachment(5, 6, "report.json", "application/json", b"{}")
        writer.add_metadata("episode", {"outcome": "success"})
        writer.finish()
    assert ours.getvalue() == theirs.getvalue()
    ours.seek(0)
    reader = SeekingReader(ours, validate_crcs=True)
    summary = reader.get_summary()
    assert summary.statistics.message_count == 1200 and summary.statistics.chunk_count > 3  # the 4 kB chunks filled up
    got = [(c.id, m.log_time, m.publish_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert got == [m for batch in batches for m in batch]
