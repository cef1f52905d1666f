"""The emulated Teensy firmware, fed bytes directly (no rig): protocol, errors, limits, test state machine.

The plant is a one-dimensional spring object between the fingers (tests/teensy_spring.py): it exercises the firmware's
state machine and motor model without the physics scene (test_teensy_rig.py uses the pybullet scene)."""

from __future__ import annotations

import numpy as np
import pytest

from touchstack.drivers.teensy import codec as c
from teensy_spring import SpringPlant
from touchstack.emulators.teensy import TeensyFirmware


class Bench:
    def __init__(self, plant: SpringPlant | None = None, **kw: object) -> None:
        self.plant = plant or SpringPlant()
        self.out = bytearray()
        self.fw = TeensyFirmware(self.plant, np.random.default_rng(1), dt_s=0.001, write=self.out.extend, **kw)
        self.t = 0.0

    def type(self, text: str) -> None:
        self.fw.on_bytes(text.encode())

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / 0.001))):
            self.t += 0.001
            self.fw.step(self.t)

    def lines(self) -> list[c.DeviceLine]:
        raw = bytes(self.out)
        self.out.clear()
        return [c.parse_device_line(x) for x in raw.split(b"\n") if x.strip()]

    def ask(self, text: str) -> c.DeviceLine:
        self.type(text + "\r\n")
        replies = [x for x in self.lines() if isinstance(x, (c.Reply, c.ErrorReply))]
        assert len(replies) == 1, replies
        return replies[0]


def test_typed_version_query_without_checksum() -> None:
    b = Bench()
    r = b.ask("ver")
    assert isinstance(r, c.Reply) and r.name == "VER"
    assert r.fields()["protocol"] == "TSG/1.0" and r.fields()["taxels"] == "7"


def test_help_lists_every_command() -> None:
    b = Bench()
    b.type("HELP\r\n")
    lines = b.lines()
    infos = [x.text for x in lines if isinstance(x, c.Info)]
    assert isinstance(lines[-1], c.Reply) and lines[-1].values == (str(len(c.COMMANDS)),)
    for spec in c.COMMANDS:
        assert any(t.startswith(spec.name) for t in infos), spec.name


def test_backspace_edits_the_line() -> None:
    b = Bench()
    r = b.ask("VEX\x7fR")
    assert isinstance(r, c.Reply) and r.name == "VER"


@pytest.mark.parametrize("line,code", [
    ("FROB", c.ErrorCode.UNKNOWN_COMMAND),
    ("POS", c.ErrorCode.BAD_ARGUMENT),
    ("POS abc", c.ErrorCode.BAD_ARGUMENT),
    ("POS 500", c.ErrorCode.OUT_OF_RANGE),
    ("POS nan", c.ErrorCode.OUT_OF_RANGE),
    ("VEL 1e9", c.ErrorCode.OUT_OF_RANGE),
    ("CLOSE 16", c.ErrorCode.FORCE_LIMIT),
    ("FORCE 15.5", c.ErrorCode.FORCE_LIMIT),
    ("TEST fmax=20", c.ErrorCode.FORCE_LIMIT),
    ("TEST force=9 fmax=5", c.ErrorCode.OUT_OF_RANGE),
    ("TEST bogus=1", c.ErrorCode.BAD_ARGUMENT),
    ("TEST speed=x", c.ErrorCode.BAD_ARGUMENT),
    ("STREAM -1", c.ErrorCode.OUT_OF_RANGE),
    ("CRC MAYBE", c.ErrorCode.BAD_ARGUMENT),
    ("VER*0000", c.ErrorCode.CHECKSUM),
    ("VER*12", c.ErrorCode.CHECKSUM),
    ("@x VER", c.ErrorCode.BAD_ARGUMENT),
    ("CAL 99 1", c.ErrorCode.OUT_OF_RANGE),
])
def test_bad_input_gets_an_error_reply(line: str, code: c.ErrorCode) -> None:
    b = Bench()
    r = b.ask(line)
    assert isinstance(r, c.ErrorReply), r
    assert r.code == code, r
    assert b.ask("VER").name == "VER"  # and the firmware is still alive


def test_binary_garbage_never_crashes() -> None:
    b = Bench()
    rng = np.random.default_rng(3)
    b.fw.on_bytes(bytes(rng.integers(0, 256, 5000, dtype=np.uint8)))
    b.type("\r\n")
    b.lines()  # every reply still parses (sealed lines)
    assert isinstance(b.ask("VER"), c.Reply)


def test_too_long_line_is_rejected() -> None:
    b = Bench()
    r = b.ask("X" * 300)
    assert isinstance(r, c.ErrorReply) and r.code == c.ErrorCode.LINE_TOO_LONG


def test_request_id_and_checksum_are_echoed_and_required_when_asked() -> None:
    b = Bench()
    b.fw.on_bytes(c.command_line(c.Command("CRC", ("REQUIRE",), req_id=7)))
    r = b.lines()[-1]
    assert isinstance(r, c.Reply) and r.req_id == 7 and r.values == ("REQUIRE",)
    r2 = b.ask("VER")
    assert isinstance(r2, c.ErrorReply) and r2.code == c.ErrorCode.CHECKSUM_REQUIRED
    assert isinstance(b.ask("CRC OPTIONAL"), c.Reply)  # the way back is typeable
    assert isinstance(b.ask("VER"), c.Reply)


def test_open_close_move_the_fingers_and_close_squeezes_with_the_asked_force() -> None:
    b = Bench(SpringPlant(width_m=0.05, stiffness_n_m=3000.0, opening_m=0.03))
    assert isinstance(b.ask("OPEN"), c.Reply)
    b.run(2.0)
    assert b.plant.x == pytest.approx(0.11, abs=1e-4)
    assert isinstance(b.ask("CLOSE 6"), c.Reply)
    b.run(2.0)
    assert b.plant.f == pytest.approx(6.0, rel=0.02)
    b.type("GET\r\n")
    f = [x for x in b.lines() if isinstance(x, c.Sample)][-1]
    assert f.grip_mn == pytest.approx(6000, rel=0.05)
    assert f.position_um == pytest.approx(b.plant.x * 1e6, abs=5)


def test_backlash_delays_the_fingers_on_reversal() -> None:
    b = Bench(SpringPlant(width_m=0.0, opening_m=0.04))
    b.ask("VEL 10")
    b.run(0.2)
    x0 = b.plant.x
    b.ask("VEL -10")
    b.run(0.01)  # 0.1 mm of motor travel: inside the 0.3 mm gap, the fingers have not moved
    assert b.plant.x == pytest.approx(x0, abs=1e-9)
    b.run(0.1)
    assert b.plant.x < x0 - 0.0005


def test_stream_rate_sets_frames_per_sim_second() -> None:
    b = Bench()
    b.ask("STREAM 200")
    b.run(1.0)
    frames = [x for x in b.lines() if isinstance(x, c.Sample)]
    # the 5 ms grid starts at the STREAM command (t=0): a frame at the first step, then 0.005 s ... 1.000 s
    assert len(frames) == 201
    dt = np.diff([f.t_us for f in frames[1:]])
    assert np.all(dt == 5000)
    assert [f.seq for f in frames] == list(range(201))
    assert max(abs(f.velocity_um_s) for f in frames) < 100  # at rest: encoder noise only


def _run_test(b: Bench, args: str = "") -> tuple[list[c.Sample], c.Event]:
    r = b.ask(f"TEST {args}")
    assert isinstance(r, c.Reply) and r.values[0] == "STARTED", r
    frames: list[c.Sample] = []
    for _ in range(100):
        b.run(0.1)
        lines = b.lines()
        frames += [x for x in lines if isinstance(x, c.Sample)]
        done = [x for x in lines if isinstance(x, c.Event) and x.words[:1] == ("DONE",)]
        if done:
            return frames, done[0]
    raise AssertionError("tactile test never ended")


def test_tactile_test_on_a_stiff_object_acquires_the_force() -> None:
    b = Bench(SpringPlant(width_m=0.05, stiffness_n_m=20000.0))
    frames, done = _run_test(b, "force=4 fmax=8 dmax=5 rate=50")
    assert done.get("result") == "ACQUIRED"
    assert float(done.get("force_n")) == pytest.approx(4.0, rel=0.1)
    assert float(done.get("deform_mm")) < 1.0
    assert max(sum(f.taxels_mn) for f in frames) / 1000 <= 8.0 * 2
    assert all(f.status & c.STATUS_TEST for f in frames[:-1])


def test_tactile_test_on_a_soft_object_stops_at_the_deformation_limit() -> None:
    b = Bench(SpringPlant(width_m=0.05, stiffness_n_m=300.0))
    frames, done = _run_test(b, "force=4 fmax=8 dmax=3 rate=50")
    assert done.get("result") == "DEFORM_LIMIT"
    assert float(done.get("deform_mm")) == pytest.approx(3.0, abs=0.3)
    assert float(done.get("force_n")) < 4.0


def test_tactile_test_without_object_reports_no_contact() -> None:
    b = Bench(SpringPlant(width_m=0.0))
    frames, done = _run_test(b, "speed=40")
    assert done.get("result") == "NO_CONTACT"


def test_stop_aborts_a_running_test_and_busy_refuses_motion() -> None:
    b = Bench(SpringPlant(width_m=0.02))
    b.ask("TEST speed=5")
    b.run(0.2)
    r = b.ask("OPEN")
    assert isinstance(r, c.ErrorReply) and r.code == c.ErrorCode.BUSY
    b.type("STOP\r\n")
    lines = b.lines()
    done = [x for x in lines if isinstance(x, c.Event) and x.words[:1] == ("DONE",)]
    assert done and done[0].get("result") == "ABORTED"


def test_tare_zeroes_the_taxels() -> None:
    b = Bench(SpringPlant(width_m=0.0))
    b.run(0.05)
    b.ask("TARE")
    b.run(0.05)
    b.type("GET\r\n")
    f = [x for x in b.lines() if isinstance(x, c.Sample)][-1]
    assert max(abs(v) for v in f.taxels_mn) < 40  # noise only (1.5 counts ≈ 7.5 mN σ)


def test_flim_cannot_exceed_the_current_limit() -> None:
    b = Bench()
    r = b.ask("ILIM 100")
    assert isinstance(r, c.Reply)
    flim = float(r.fields()["flim"])
    assert flim == pytest.approx(0.1 * b.fw.newton_per_amp, rel=1e-3)
    assert isinstance(b.ask(f"FLIM {flim + 1}"), c.ErrorReply)


def test_can_commands_share_the_handlers() -> None:
    sent: list[tuple[int, bytes]] = []
    plant = SpringPlant(width_m=0.05, stiffness_n_m=20000.0)
    fw = TeensyFirmware(plant, np.random.default_rng(1), dt_s=0.001, send_can=lambda i, d: sent.append((i, d)))
    fw.on_can(c.can_id(c.FN_COMMAND, 1), c.CanCommand(0x01, 5).pack())
    fid, data = sent[-1]
    assert fid == c.can_id(c.FN_REPLY, 1)
    rep = c.CanReply.unpack(data)
    assert (rep.op, rep.req, rep.code) == (0x01, 5, 0) and rep.value >> 24 == 1
    fw.on_can(c.can_id(c.FN_COMMAND, 1), c.CanCommand(c.OP_SET, 6, 25000, c.SETTINGS["FLIM"][0]).pack())
    assert c.CanReply.unpack(sent[-1][1]).code == c.ErrorCode.OUT_OF_RANGE  # 25 N > the 400 mA current-limited force
    fw.on_can(c.can_id(c.FN_COMMAND, 1), c.CanCommand(0x0B, 7, 100_000, 1).pack())  # STREAM 100 Hz
    sent.clear()
    asm = c.CanFrameAssembler()
    for k in range(100):
        fw.step((k + 1) * 0.001)
    samples = [s for i, d in sent if (fn := c.split_can_id(i)) and fn[0] >= c.FN_FRAME
               for s in [asm.feed(fn[0], d)] if s is not None]
    assert len(samples) == 11 and asm.incomplete == 0  # t = 1 ms, 10 ms, ..., 100 ms
    fw.on_can(c.can_id(c.FN_COMMAND, 2), c.CanCommand(0x01, 5).pack())  # another node's command: ignored
    assert c.split_can_id(sent[-1][0]) != (c.FN_REPLY, 2)


def _squeeze_sum(b: Bench) -> float:
    """Close on the spring with 6 N, read the taxel sum, open again."""
    b.ask("CLOSE 6")
    b.run(2.0)
    b.type("GET\r\n")
    f = [x for x in b.lines() if isinstance(x, c.Sample)][-1]
    b.ask("OPEN")
    b.run(1.5)
    return sum(f.taxels_mn) / 1000.0


def test_drift_is_off_by_default_and_seed_002_like_when_on() -> None:
    # the trend per squeeze over 12 squeezes: a line through single frames, whose noise (σ of a 14-taxel sum ≈ 28 mN)
    # leaves the slope a standard error of ~2.3 mN per squeeze
    n = np.arange(12)
    steady = Bench(SpringPlant(width_m=0.05, stiffness_n_m=3000.0, opening_m=0.08))
    first = [_squeeze_sum(steady) for _ in n]
    assert np.ptp(first) < 0.2  # repeatable squeezes: noise only
    assert abs(np.polyfit(n, first, 1)[0]) < 0.012
    drifting = Bench(SpringPlant(width_m=0.05, stiffness_n_m=3000.0, opening_m=0.08), drift=True)
    sums = [_squeeze_sum(drifting) for _ in n]
    # the same squeeze reads lower with use (pad wear, 0.4 % per squeeze of ~6 N: -24 mN) and with the board
    # warming up (sensitivity per kelvin)
    assert np.polyfit(n, sums, 1)[0] < -0.012
    drifting.run(0.05)
    drifting.type("GET\r\n")
    idle = [x for x in drifting.lines() if isinstance(x, c.Sample)][-1]
    steady.run(0.05)
    steady.type("GET\r\n")
    idle_steady = [x for x in steady.lines() if isinstance(x, c.Sample)][-1]
    # 28 s after power-on the board is ~0.7 K warmer: unloaded taxels read ~2 counts (~10 mN) above zero
    assert np.mean(idle.taxels_mn) > 6 > abs(np.mean(idle_steady.taxels_mn))
    drifting.ask("TARE")  # what the seed's users had to do: re-zero (and recalibrate) before each session
    drifting.run(0.05)
    drifting.type("GET\r\n")
    after = [x for x in drifting.lines() if isinstance(x, c.Sample)][-1]
    assert abs(np.mean(after.taxels_mn)) < 10


def test_cal_ref_sets_a_gain_from_a_known_load() -> None:
    b = Bench(SpringPlant(width_m=0.05, stiffness_n_m=3000.0, opening_m=0.08))
    b.run(0.05)
    b.ask("TARE")
    b.ask("CLOSE 4")
    b.run(1.0)
    true_n = 4.0 * 0.3  # the spring plant puts 30 % of the grip on taxel 3
    r = b.ask(f"CAL REF 3 {true_n}")
    assert isinstance(r, c.Reply)
    b.run(0.01)
    b.type("GET\r\n")
    f = [x for x in b.lines() if isinstance(x, c.Sample)][-1]
    assert f.taxels_mn[3] == pytest.approx(true_n * 1000, rel=0.03)
    b.type("CAL\r\n")
    infos = [x for x in b.lines() if isinstance(x, c.Info)]
    assert len(infos) == 14 and f"{float(r.values[1]):.4f}" in infos[3].text
    assert isinstance(b.ask("CAL RESET"), c.Reply)


def test_home_zeroes_the_encoder_at_the_closed_stop() -> None:
    b = Bench(SpringPlant(width_m=0.0, opening_m=0.01))
    b.fw._home_offset_m = 0.002  # as if the encoder had slipped by 2 mm
    b.ask("HOME")
    b.run(3.0)
    assert b.fw.mode == "idle"
    assert b.fw.opening_m() == pytest.approx(b.plant.x, abs=5e-4)


def test_parameter_overrides_are_checked() -> None:
    from touchstack.emulators.teensy import load_params

    assert load_params({"motor.backlash_m": 0.001})["motor"]["backlash_m"] == 0.001
    assert load_params({"taxels": {"noise_counts": 0.0}})["taxels"]["noise_counts"] == 0.0
    with pytest.raises(ValueError, match="motor.bogus"):
        load_params({"motor.bogus": 1})


def test_tactile_test_never_exceeds_fmax_as_the_taxels_see_it() -> None:
    # taxel 3 of each finger miscalibrated to read 3x: the fingers' taxel sums pass fmax before the grip (from the
    # motor current) reaches the target, and the test stops there
    b = Bench(SpringPlant(width_m=0.05, stiffness_n_m=20000.0))
    gain = float(b.fw.taxels.gain_mn[3])
    b.ask(f"CAL 3 {gain * 3:.4f}")
    b.ask(f"CAL 10 {float(b.fw.taxels.gain_mn[10]) * 3:.4f}")
    frames, done = _run_test(b, "force=6 fmax=7 dmax=5 rate=200")
    assert done.get("result") == "FORCE_LIMIT"
    assert float(done.get("force_n")) < 6.0
    during = [f for f in frames if f.status & c.STATUS_TEST]
    assert max(sum(f.taxels_mn[:7]) for f in during) / 1000 < 7.0 + 0.3  # checked every 1 ms control period
