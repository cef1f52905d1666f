"""`touchstack echo` and `touchstack record` as subprocesses, decoding a live stream another process publishes
(tests/bus_peer.py). Hermetic: explicit tcp endpoint on 127.0.0.1, multicast scouting off."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from bus_peer import expected_skips, free_endpoint, start_peer, stop_peer

KEY = "touchstack/testrig/gripper/joint_states"


def touchstack(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "touchstack.apps.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def run_against_peer(cli_args: list[str], peer_args: list[str]) -> subprocess.CompletedProcess[str]:
    """Start the publisher (listening), then the CLI (connecting); the publisher waits for the CLI's subscriber."""
    ep = free_endpoint()
    peer = start_peer(ep, *peer_args)
    try:
        return touchstack(*cli_args, "--connect", ep, "--no-multicast")
    finally:
        stop_peer(peer)


def test_echo_count_decodes_live_stream() -> None:
    r = run_against_peer(["echo", KEY, "--count", "3", "--timeout", "30"], [])
    assert r.returncode == 0, r.stderr
    docs = [d for d in r.stdout.split("---\n") if d.strip()]
    assert len(docs) == 3
    first = None
    for i, doc in enumerate(docs):
        meta = doc.splitlines()[0]
        assert meta.startswith(f"# {KEY} [sensor_msgs/msg/JointState] seq=")
        seq = int(meta.split("seq=")[1].split()[0])
        first = seq if first is None else first
        assert seq == first + i  # nothing skipped, nothing lost
        assert f"device_time={10 + 0.01 * seq:.6f}s" in meta
        assert "name: [gripper_opening]" in doc
        assert f"position: [{0.001 * seq}]" in doc
        assert f"effort: [{0.5 * seq}]" in doc
        assert "frame_id: gripper" in doc


def test_echo_json_counts_gaps() -> None:
    r = run_against_peer(["echo", "touchstack/testrig/**", "--count", "12", "--json", "--timeout", "30"],
                         ["--skip-every", "4"])
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    seqs = [row["seq"] for row in rows]
    skipped = expected_skips(seqs[0], seqs[-1], 4)
    assert seqs == sorted(set(range(seqs[0], seqs[-1] + 1)) - skipped) and len(rows) == 12
    assert [row["msg"]["position"][0] for row in rows] == pytest.approx([0.001 * q for q in seqs])
    assert f"{len(skipped)} lost (sequence gaps)" in r.stderr


def test_echo_once_times_out_without_publisher() -> None:
    r = touchstack("echo", KEY, "--once", "--timeout", "0.5", "--connect", free_endpoint(), "--no-multicast")
    assert r.returncode == 1
    assert "timeout: 0 message(s)" in r.stderr


def test_record_mcap_readable_without_touchstack(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    r = run_against_peer(["record", "touchstack/testrig/**", "--out", str(out), "--count", "12"], ["--skip-every", "5"])
    assert r.returncode == 0, r.stderr
    assert "wrote 12 messages on 1 channel(s)" in r.stderr
    with out.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 12
        (schema,) = summary.schemas.values()
        assert (schema.name, schema.encoding) == ("sensor_msgs/msg/JointState", "ros2msg")
        (channel,) = summary.channels.values()
        assert (channel.topic, channel.message_encoding) == (f"/{KEY}", "cdr")
        assert reader.get_header().profile == "ros2"
        rows = [(msg.sequence, msg.publish_time, decoded.position[0], decoded.effort[0])
                for _, _, msg, decoded in reader.iter_decoded_messages()]
    seqs = [row[0] for row in rows]
    skipped = expected_skips(seqs[0], seqs[-1], 5)
    assert seqs == sorted(set(range(seqs[0], seqs[-1] + 1)) - skipped)
    assert f"{len(skipped)} lost" in r.stderr
    assert [row[1] for row in rows] == [round((10 + 0.01 * q) * 1e9) for q in seqs]
    assert [row[2] for row in rows] == pytest.approx([0.001 * q for q in seqs])
    assert [row[3] for row in rows] == pytest.approx([0.5 * q for q in seqs])


def test_help_everywhere(capsys: pytest.CaptureFixture[str]) -> None:
    from touchstack.apps.cli import build_parser

    parser = build_parser()
    for cmd in ("serve", "echo", "info", "record"):
        with pytest.raises(SystemExit) as e:
            parser.parse_args([cmd, "--help"])
        out = capsys.readouterr().out
        assert e.value.code == 0 and "--no-multicast" in out and "--connect" in out and "--listen" in out, cmd
    r = touchstack("echo", "--help")  # and through the real entry point once
    assert r.returncode == 0 and "--once" in r.stdout and "--count N" in r.stdout


def test_record_until_sigterm_leaves_a_complete_file(tmp_path: Path) -> None:
    import re
    import signal
    import time

    out = tmp_path / "stopped.mcap"
    ep = free_endpoint()
    peer = start_peer(ep)
    try:
        rec = subprocess.Popen([sys.executable, "-m", "touchstack.apps.cli", "record", "touchstack/**", "--out",
                                str(out), "--compression", "lz4", "--connect", ep, "--no-multicast"],
                               stderr=subprocess.PIPE, text=True)
        assert rec.stderr is not None
        assert rec.stderr.readline().startswith("recording touchstack/**")
        time.sleep(3.0)
        rec.send_signal(signal.SIGTERM)
        assert rec.wait(timeout=30) == 0
        tail = rec.stderr.read()
    finally:
        stop_peer(peer)
    written = int(re.search(r"wrote (\d+) messages", tail).group(1))  # type: ignore[union-attr]
    assert written > 0
    with out.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == written
        decoded = [d for _, _, _, d in reader.iter_decoded_messages()]
    assert all(d.name == ["gripper_opening"] for d in decoded)


def test_record_duration(tmp_path: Path) -> None:
    out = tmp_path / "timed.mcap"
    r = run_against_peer(["record", "touchstack/testrig/**", "--out", str(out), "--duration", "1.5"], [])
    assert r.returncode == 0, r.stderr
    with out.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None and summary.statistics.message_count > 0


def test_echo_learns_unknown_type_from_the_node_info() -> None:
    """A type touchstack does not ship: echo asks the publisher's info queryable for its definition. The samples are
    encoded here with mcap_ros2's writer, so neither side's CDR comes from the code that decodes it."""
    import threading

    from mcap_ros2._dynamic import serialize_dynamic

    from touchstack.apps import bus

    typename = "labz_msgs/msg/Thing"
    schema = "string label\nfloat64[] xs\n"
    encode = serialize_dynamic(typename, schema)[typename]
    ep = free_endpoint()
    session = bus.open_session(bus.BusConfig(listen=(ep,), multicast_scouting=False))
    stop = threading.Event()

    def answer(q: object) -> None:
        body = json.dumps({"message_definitions": {typename: schema}})
        q.reply("touchstack/lab/probe/info", body)  # type: ignore[attr-defined]

    def publish() -> None:
        pub = bus.StreamPublisher(session, "touchstack/lab/probe/things", typename)
        while not stop.wait(0.02):
            pub.put(bytes(encode({"label": f"n{pub.seq}", "xs": [0.5, float(pub.seq)]})), 1.0 + pub.seq)

    qbl = session.declare_queryable("touchstack/lab/probe/info", answer)
    t = threading.Thread(target=publish, daemon=True)
    t.start()
    try:
        r = touchstack("echo", "touchstack/lab/probe/things", "--count", "2", "--json", "--timeout", "30",
                       "--connect", ep, "--no-multicast")
    finally:
        stop.set()
        t.join()
        qbl.undeclare()
        session.close()
    assert r.returncode == 0, r.stderr
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    for row in rows:
        assert row["type"] == typename
        assert row["msg"] == {"label": f"n{row['seq']}", "xs": [0.5, float(row["seq"])]}
        assert row["device_time_ns"] == (1 + row["seq"]) * 10**9
