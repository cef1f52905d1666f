"""``touchstack run tactile-test``: seed 002's tactile test on the Teensy gripper, its 14 forces over time, and the
cleaned 14-vector (the frame whose taxels sum highest, seed 002 §5.4).

By default it starts the built-in rig ``teensy-gripper`` in this process with the chosen object between the fingers
and drives it through the driver over the emulator's pty, exactly as it would a gripper on /dev/ttyACM0. With
``--ports-json FILE`` it connects to a running rig (``touchstack emulate teensy-gripper --ports-json FILE``) or a
config of real hardware instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np

RIG = "teensy-gripper"


def register(sub: Any) -> None:
    p = sub.add_parser("tactile-test", help="seed 002's tactile test on the Teensy gripper (14 taxel forces)",
                       description="Close on an object until contact, add force until the contact force is acquired "
                                   "(never beyond the deformation or force limit), stream the 14 taxel forces, and "
                                   "print or plot them with the cleaned 14-vector.")
    p.add_argument("--object", help="object between the fingers: plastic_bottle, soda_can, ball, tomato (built-in "
                                    "rig; with --ports-json the running rig's object is used)")
    p.add_argument("--state", help="object state: full/empty (plastic_bottle, soda_can), hard/soft (ball), "
                                   "ripe/unripe (tomato); default: the object's first state")
    p.add_argument("--json", action="store_true", help="print frames, the end state and `cleaned` as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="save a plot of the 14 forces over time")
    p.add_argument("--seed", type=int, default=0, help="rig seed (built-in rig)")
    p.add_argument("--ports-json", metavar="FILE", help="a running rig's ports JSON (or a device config) instead "
                                                        "of starting the built-in rig")
    p.add_argument("--device", default="gripper", help="device name in the rig/config (default gripper)")
    p.add_argument("--link", choices=("serial", "can"), default="serial",
                   help="built-in rig: serve the gripper on its pty (default) or on CAN (udp_multicast)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="built-in rig override (touchstack emulate --set syntax)")
    p.add_argument("--force", type=float, default=4.0, metavar="N", help="contact force to acquire (default 4)")
    p.add_argument("--max-force", type=float, default=10.0, metavar="N", help="never exceed (default 10)")
    p.add_argument("--max-deformation", type=float, default=6.0, metavar="MM",
                   help="never close more than this past first contact (default 6)")
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="frame rate during the test")
    p.set_defaults(func=run)


def rig_sets(obj: str | None, state: str | None, link: str, device: str = "gripper") -> list[str]:
    """``--set`` overrides putting ``obj`` in ``state`` into the built-in rig and choosing the gripper's link."""
    sets = []
    if obj:
        entry = f'{{ name = "{obj}"' + (f', state = "{state}"' if state else "") + " }"
        sets.append(f"scene.objects=[{entry}]")
    if link == "can":
        sets.append(f'{device}.link="can"')
    return sets


def run(args: argparse.Namespace) -> int:
    from touchstack.drivers import ConfigError, load_config, open_device
    from touchstack.drivers.teensy.driver import TeensyGripper
    from touchstack.perception.tactile_test import clean_tactile_test, peak_row_index

    with ExitStack() as stack:
        if args.ports_json:
            cfg = load_config(args.ports_json)
            if args.device not in cfg.devices:
                raise ConfigError("no such device", source=cfg.source, key=args.device,
                                  allowed=", ".join(cfg.devices))
            entry = cfg.devices[args.device].entry()
        else:
            if not args.object:
                raise ConfigError("--object is required with the built-in rig", key="--object",
                                  allowed="plastic_bottle, soda_can, ball, tomato")
            from touchstack.emulators.rig import Rig

            # CAN on python-can's udp_multicast runs at real time: a rig many times faster than real time outruns
            # the receiving socket (frames would be counted as lost, not delivered)
            speed = 1.0 if args.link == "can" else None
            rig = stack.enter_context(Rig(RIG, seed=args.seed, speed=speed,
                                          sets=rig_sets(args.object, args.state, args.link, args.device) + args.sets))
            entry = {k: v for k, v in rig.ports_json()[args.device].items()}
        drv = open_device(entry, name=args.device)
        if not isinstance(drv, TeensyGripper):
            raise ConfigError("not a Teensy gripper", key=args.device, value=entry.get("type"),
                              allowed="teensy-gripper")
        gripper = stack.enter_context(drv)
        gripper.set_stream_rate(0)
        res = gripper.run_tactile_test(force_n=args.force, max_force_n=args.max_force,
                                       max_deformation_m=args.max_deformation / 1000.0, rate_hz=args.rate)
        health = gripper.health.snapshot()
    if len(res.times_s) == 0:
        print("tactile test: the gripper streamed no frames", file=sys.stderr)
        return 1
    cleaned = clean_tactile_test(res.taxels_n)
    peak = peak_row_index(res.taxels_n)
    t = res.times_s - res.times_s[0]
    if args.plot:
        _plot(Path(args.plot), t, res.taxels_n, peak, f"{args.object or ''} {args.state or ''} — {res.result}")
    if args.json:
        out = {"object": args.object, "state": args.state, "result": res.result, "force_n": res.force_n,
               "deformation_m": res.deformation_m, "contact_opening_m": res.contact_opening_m, "end": res.end,
               "frames": [{"t_s": float(res.times_s[i]), "taxels_n": [round(float(v), 4) for v in res.taxels_n[i]],
                           "opening_m": float(res.opening_m[i]), "grip_n": float(res.grip_n[i]),
                           "current_a": float(res.current_a[i])} for i in range(len(t))],
               "peak_index": peak, "cleaned": [round(float(v), 4) for v in cleaned], "health": health}
        json.dump(out, sys.stdout)
        print()
        return 0
    print(f"tactile test: {args.object or '(rig object)'} {args.state or ''}: {res.result}, grip {res.force_n:.2f} N, "
          f"deformation {res.deformation_m * 1000:.2f} mm past contact at {res.contact_opening_m * 1000:.1f} mm, "
          f"{len(t)} frames over {t[-1]:.2f} s (device time)")
    print("  t_s     " + " ".join(f"{n:>5}" for n in [f"a{i}" for i in range(7)] + [f"b{i}" for i in range(7)]))
    step = max(1, len(t) // 25)
    for i in list(range(0, len(t), step)) + ([peak] if peak % step else []):
        mark = " <- peak" if i == peak else ""
        print(f"  {t[i]:6.2f}  " + " ".join(f"{v:5.2f}" for v in res.taxels_n[i]) + mark)
    print("cleaned (N): " + " ".join(f"{v:.3f}" for v in cleaned))
    print(f"health: {health}")
    return 0


def _plot(path: Path, t: np.ndarray, forces: np.ndarray, peak: int, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    colors = plt.get_cmap("tab20").colors  # type: ignore[attr-defined]
    for j in range(forces.shape[1]):
        ax.plot(t, forces[:, j], lw=1.2, ls="-" if j < 7 else "--", color=colors[(j % 7) * 2 + j // 7],
                label=f"{'ab'[j // 7]}{j % 7}")
    ax.axvline(t[peak], color="k", lw=0.8, alpha=0.6)
    ax.set_xlabel("device time (s)")
    ax.set_ylabel("contact force (N)")
    ax.set_title(f"tactile test {title}".strip())
    ax.legend(ncol=7, fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
