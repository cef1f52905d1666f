"""The bus between two processes: a publisher process (tests/bus_peer.py) and a subscriber here, on an explicit tcp
endpoint with multicast scouting off. Checks encoding, attachment, gap counting, and decodes the CDR with mcap_ros2's
own deserializer (independent of rosbags, which encoded it)."""

from __future__ import annotations

import threading
import time

import pytest
from mcap_ros2._dynamic import generate_dynamic

from bus_peer import expected_skips, free_endpoint, start_peer, stop_peer
from touchstack.apps import bus, messages

JS = "sensor_msgs/msg/JointState"


def test_two_processes_encoding_attachment_gaps() -> None:
    ep = free_endpoint()
    proc = start_peer(ep, "--skip-every", "4")
    got: list[tuple[str, str, bytes, bytes]] = []
    lock = threading.Lock()
    session = bus.open_session(bus.BusConfig(connect=(ep,), multicast_scouting=False))

    def on_sample(s: object) -> None:
        with lock:
            got.append((str(s.key_expr), str(s.encoding), s.payload.to_bytes(),  # type: ignore[attr-defined]
                        s.attachment.to_bytes()))  # type: ignore[attr-defined]

    sub = session.declare_subscriber("touchstack/testrig/*/joint_states", on_sample)
    try:
        deadline = time.monotonic() + 30.0
        while len(got) < 12 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        sub.undeclare()
        session.close()
        stop_peer(proc)

    assert len(got) >= 12
    decode = generate_dynamic(JS, messages.message_definition(JS))[JS]
    gaps = bus.GapCounter()
    seqs = []
    for key, enc, payload, att in got:
        assert key == "touchstack/testrig/gripper/joint_states"
        assert enc == f"application/cdr;{JS}"
        assert bus.typename_of(enc) == JS
        seq, t_ns = bus.unpack_attachment(att)
        gaps.feed(key, seq)
        seqs.append(seq)
        msg = decode(payload)
        assert msg.name == ["gripper_opening"]
        assert msg.position == [pytest.approx(0.001 * seq)]
        assert msg.effort == [pytest.approx(0.5 * seq)]
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t_ns == round((10 + 0.01 * seq) * 1e9)
    # every message the peer published while we listened arrived, in order; the ones it skipped are counted as lost
    skipped = expected_skips(seqs[0], seqs[-1], 4)
    assert seqs == sorted(set(range(seqs[0], seqs[-1] + 1)) - skipped)
    assert len(skipped) >= 2
    assert (gaps.received, gaps.lost, gaps.duplicates, gaps.restarts) == (len(seqs), len(skipped), 0, 0)


def test_keys() -> None:
    assert bus.stream_key("bench", "gripper", "joint_states") == "touchstack/bench/gripper/joint_states"
    assert bus.cmd_key("bench", "gripper", "position") == "touchstack/bench/gripper/cmd/position"
    assert bus.info_key("bench", "g") == "touchstack/bench/g/info"
    assert bus.split_key("touchstack/bench/g/cmd/open") == ("bench", "g", "cmd/open")
    for bad in ("", "a/b", "a*", "x y", "$z"):
        with pytest.raises(ValueError, match="cannot be part of a zenoh key"):
            bus.stream_key("bench", bad, "s")
    with pytest.raises(ValueError):
        bus.split_key("other/bench/g")


def test_attachment_layout() -> None:
    raw = bus.pack_attachment(7, 1.5)
    assert raw == (7).to_bytes(8, "little") + (1_500_000_000).to_bytes(8, "little", signed=True)
    assert bus.unpack_attachment(raw + b"future") == (7, 1_500_000_000)
    with pytest.raises(bus.ProtocolError, match="16"):
        bus.unpack_attachment(raw[:10])
    with pytest.raises(bus.ProtocolError):
        bus.unpack_attachment(None)


def test_gap_counter_restart_and_duplicates() -> None:
    g = bus.GapCounter()
    for s in (0, 1, 4, 4, 0, 1, 3):
        g.feed("k", s)
    g.feed("other", 10)  # first message of another key is no gap
    assert (g.received, g.lost, g.duplicates, g.restarts) == (8, 3, 1, 1)


def test_bus_config_to_zenoh() -> None:
    cfg = bus.parse_bus_config({"mode": "client", "connect": ["tls/router.lab:7447"], "multicast_scouting": False,
                                "tls_root_ca_certificate": "/etc/ca.pem"})
    z = bus.zenoh_config(cfg)
    assert z.get_json("mode") == '"client"'
    assert z.get_json("connect/endpoints") == '["tls/router.lab:7447"]'
    assert z.get_json("scouting/multicast/enabled") == "false"
    assert z.get_json("transport/link/tls/root_ca_certificate") == '"/etc/ca.pem"'
    assert bus.zenoh_config(bus.BusConfig()).get_json("mode") == '"peer"'


@pytest.mark.parametrize("raw, key, text", [
    ({"mdoe": "peer"}, "bus.mdoe", "allowed: mode, connect"),
    ({"mode": "broker"}, "bus.mode", "'peer', 'client', 'router'"),
    ({"connect": "tcp/1.2.3.4:7447"}, "bus.connect", "expected a list"),
    ({"listen": ["127.0.0.1:7447"]}, "bus", "not a zenoh locator"),
    ({"multicast_scouting": "no"}, "bus.multicast_scouting", "expected true or false"),
])
def test_bus_config_errors(raw: dict[str, object], key: str, text: str) -> None:
    with pytest.raises(bus.ConfigError) as e:
        bus.parse_bus_config(raw, source="rig.toml")
    assert e.value.key == key
    assert "rig.toml" in str(e.value) and text in str(e.value)
