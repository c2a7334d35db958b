"""Where the MCAP episode log's CPU time goes (docs/LOGS.md): the fast-cell episode run
with `log_path` a few times, the recorder's parts timed in the process (CPU time): its
ticks (SIA's goal, the proposal, the mode changes), the drains of the sinks (and the tool
pose's forward kinematics), the writer's flushes (encoding, chunk, file), the recorder's
set-up and close; the per-step check in between is not timed (timing it would cost more
than it does) and is counted as calls. Then the file writers alone: the CPU time a
message of the episode's size costs through mcap's Writer and through McapFileWriter.

    PYTHONPATH=. nice -n 5 python tools/log_cost_breakdown.py --repeats 3 --json docs/figures/log_cost_breakdown.json
"""

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import drake_insert.episode.run as run
import drake_insert.systems.mcap_log as mcap_log
import drake_insert.systems.mcap_logger as mcap_logger
from drake_insert.scenario import FAST_SCENARIO, LoadScenario

PARTS = {
    "tick": (mcap_logger.McapRecorder, "_tick"),
    "drain": (mcap_logger.McapRecorder, "_drain"),
    "flush": (mcap_log.EpisodeLogWriter, "flush"),
    "make_recorder": (run, "MakeRecorder"),
    "close": (mcap_logger.McapRecorder, "Close"),
}


def WriterMicroseconds(n: int = 8000, repeats: int = 7) -> dict[str, float]:
    """CPU µs a message (90 bytes, 3 channels, one chunk) through mcap's Writer and ours."""
    import io

    from mcap.writer import CompressionType, Writer

    from drake_insert.systems.mcap_file import McapFileWriter

    messages = [(1 + i % 3, 1000 * i, 1000 * i, bytes(90)) for i in range(n)]

    def Theirs() -> float:
        writer = Writer(io.BytesIO(), compression=CompressionType.ZSTD)
        writer.start("ros2", "x")
        schema = writer.register_schema("a", "ros2msg", b"")
        for _ in range(3):
            writer.register_channel("/a", "cdr", schema)
        start = time.process_time()
        for channel, log_ns, publish_ns, data in messages:
            writer.add_message(channel, log_time=log_ns, data=data, publish_time=publish_ns)
        writer.flush()
        return time.process_time() - start

    def Ours() -> float:
        writer = McapFileWriter(io.BytesIO())
        writer.start("ros2", "x")
        schema = writer.register_schema("a", "ros2msg", b"")
        for _ in range(3):
            writer.register_channel("/a", "cdr", schema)
        start = time.process_time()
        writer.add_messages(messages)
        writer.flush()
        return time.process_time() - start

    return {
        "mcap_writer_us_per_message": 1e6 * statistics.median(Theirs() for _ in range(repeats)) / n,
        "mcap_file_writer_us_per_message": 1e6 * statistics.median(Ours() for _ in range(repeats)) / n,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--json")
    args = parser.parse_args()
    spent: dict[str, float] = {}
    calls = {"record": 0}
    depth = [0]  # a part called inside another (Close's last drain) counts as the outer one's
    for key, (owner, name) in PARTS.items():
        original = getattr(owner, name)

        def Timed(*a, _original=original, _key=key, **k):
            if depth[0]:
                return _original(*a, **k)
            depth[0] += 1
            start = time.process_time()
            try:
                return _original(*a, **k)
            finally:
                spent[_key] = spent.get(_key, 0.0) + time.process_time() - start
                depth[0] -= 1

        setattr(owner, name, Timed)
    record = mcap_logger.McapRecorder.Record

    def Counted(self, root_context):
        calls["record"] += 1
        return record(self, root_context)

    mcap_logger.McapRecorder.Record = Counted
    scenario = LoadScenario(FAST_SCENARIO)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeats):
            spent.clear()
            calls["record"] = 0
            start = time.process_time()
            result = run.RunEpisode(scenario, seed=args.seed, log_path=Path(folder) / "episode.mcap")
            cpu = time.process_time() - start
            rows.append({"episode_cpu_s": cpu, **{f"{k}_cpu_s": v for k, v in spent.items()}, "record_calls": calls["record"]})
            rows[-1]["timed_share"] = sum(spent.values()) / cpu
            print(json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in rows[-1].items()}), flush=True)
    summary = {
        "command": "tools/log_cost_breakdown.py",
        "seed": args.seed,
        "sim_time_s": result.report["sim_time_s"],
        "runs": rows,
        "timed_share_median": statistics.median(r["timed_share"] for r in rows),
        **WriterMicroseconds(),
    }
    print(f"recorder CPU share of the episode (median): {summary['timed_share_median']:.4f}")
    print(
        f"writer CPU per message: mcap Writer {summary['mcap_writer_us_per_message']:.2f} us, "
        f"McapFileWriter {summary['mcap_file_writer_us_per_message']:.2f} us"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
