"""BioTac end to end as a user runs it: rig process (replaying a real trial) → `touchstack serve` (device node) →
`touchstack record` → MCAP decoded with an independent reader (mcap_ros2), every value compared with the npz.
Hermetic bus: explicit tcp endpoint on 127.0.0.1, multicast scouting off."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from biotac_helpers import replay_spec
from bus_peer import free_endpoint
from test_biotac_driver import recording

OBJ, TRIAL = "hard_rough_foam", "hard_rough_foam_pdc100_1cm_01"


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "touchstack.apps.cli", *args]


def test_rig_node_record_mcap_reproduces_the_recording(tmp_path: Path) -> None:
    ports = tmp_path / "ports.json"
    out = tmp_path / "biotac.mcap"
    ep = free_endpoint()
    procs = [subprocess.Popen(cli("emulate", "biotac-gripper", "--fast", "--ports-json", str(ports),
                                  "--status-every", "0", "--set", f"biotac.source={replay_spec(OBJ, TRIAL)}",
                                  "--set", "scene.objects=[]"),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)]
    try:
        deadline = time.monotonic() + 60
        while not ports.exists():
            assert procs[0].poll() is None and time.monotonic() < deadline, procs[0].stderr
            time.sleep(0.05)
        time.sleep(0.2)
        assert json.loads(ports.read_text())["biotac"]["type"] == "biotac"
        serve = subprocess.Popen(cli("serve", str(ports), "--listen", ep, "--no-multicast"),
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(serve)
        assert serve.stdout is not None
        for line in serve.stdout:  # wait until the node serves (imports take a while on a loaded machine)
            if line.startswith("serving"):
                break
        else:
            raise AssertionError("touchstack serve exited before serving")
        r = subprocess.run(cli("record", "touchstack/**", "--out", str(out), "--duration", "3", "--connect", ep,
                               "--no-multicast"), capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=20)
    rec = recording(OBJ, TRIAL)
    n_frames = len(rec["timestamps"])
    checked = set()
    with out.open("rb") as fh:
        decoded = list(make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    for _, channel, _, msg in decoded:
        if not channel.topic.endswith("/biotac/biotac"):
            continue
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        k = int(round(stamp * 100)) % n_frames  # device time: frame k of the replay
        for d in msg.bt_data:
            p = f"finger_{d.bt_position}__"
            assert d.missing == 0
            assert (d.pdc_data, d.tdc_data, d.tac_data) == (rec[p + "pdc"][k], rec[p + "tdc"][k], rec[p + "tac"][k])
            assert list(d.pac_data) == list(rec[p + "pac"][k])
            assert list(d.electrode_data) == list(rec[p + "electrodes"][k])
            assert np.isclose(d.pdc_pa, rec[p + "pdc"][k] * 36.5)
            assert len(d.pac_time_offset_ns) == 22 and d.pac_time_offset_ns[1] - d.pac_time_offset_ns[0] == 454545
            checked.add((k, d.bt_position))
    assert len(checked) > 200 and {s for _, s in checked} == {0, 1}
