"""The container-state report: Markdown with the seed's tables beside ours, and the figures a person wants to see."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any


if TYPE_CHECKING:
    from .container_state import Trial


def _confusion_md(ev: dict[str, Any]) -> str:
    labels = ev["labels"]
    letters = [chr(ord("a") + i) for i in range(len(labels))]
    lines = ["| " + " | ".join(letters) + " | true class |", "|" + "---|" * (len(labels) + 1)]
    for i, row in enumerate(ev["confusion"]):
        lines.append("| " + " | ".join(str(v) for v in row) + f" | {letters[i]} = {labels[i]} |")
    return "\n".join(lines)


def _plot_impact(impact: dict[str, list["Trial"]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex="col")
    for col, (name, title) in enumerate((("force", "pure force controller (Fig. 6)"),
                                         ("hybrid", "velocity→force switching (Fig. 7)"))):
        t = impact[name][0]
        sig = t.outcome.signals
        ts = sig["t_s"] - sig["t_s"][0]
        f = sig["force_n"].mean(axis=1)
        axes[0, col].plot(ts, sig["position_m"] * 1000)
        axes[0, col].set_ylabel("finger distance (mm)")
        axes[0, col].set_title(title)
        axes[1, col].plot(ts, f, color="tab:red")
        # the probe as the pads read it at rest (the ratio's denominator): the taxels' calibration is not the motor's
        axes[1, col].axhline(t.outcome.steady_force_n, ls="--", color="k", lw=0.8,
                             label=f"probe {t.force_n:g} N, as sensed at rest")
        axes[1, col].axhline(1.1 * t.outcome.steady_force_n, ls=":", color="gray", lw=0.8, label="probe + 10 %")
        axes[1, col].set_ylabel("fingertip force (N)")
        axes[1, col].set_xlabel("device time (s)")
        axes[1, col].legend(loc="lower right")
    fig.suptitle("Rigid block: impact force of the two grasp controllers")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_states(trials: list["Trial"], path: Path) -> None:
    """Force and distance around first contact for each state of one bottle (the seed's Fig. 7 view)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a0, a1) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    shown: set[str] = set()
    for t in trials:
        if t.obj != "juice_bottle_a" or t.state in shown or t.outcome.features is None:
            continue
        shown.add(t.state)
        sig = t.outcome.signals
        ts = sig["t_s"] - t.outcome.features.t_first_s
        a0.plot(ts, sig["position_m"] * 1000, label=t.state)
        a1.plot(ts, sig["force_n"].mean(axis=1), label=t.state)
    a0.set_ylabel("finger distance (mm)")
    a1.set_ylabel("fingertip force (N)")
    a1.set_xlabel("time from first contact (s)")
    a0.legend()
    a0.set_xlim(-0.5, 3.0)
    fig.suptitle("Odwalla-class bottle at 20 N, one trial per state")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_confusions(ev: dict[str, Any], path: Path) -> None:
    """The class and the Odwalla-state confusion matrices as images (rows: true, columns: predicted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    panels = (("container class at 20 N (Table II)", ev["class"]),
              ("Odwalla state at 23 N (Table IV)", ev["state_by_force"]["23"]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    for ax, (title, e) in zip(axes, panels):
        m = np.asarray(e["confusion"], dtype=float)
        ax.imshow(m, cmap="Blues")
        for (i, j), v in np.ndenumerate(m):
            ax.text(j, i, f"{v:g}", ha="center", va="center", color="white" if v > m.max() / 2 else "black")
        ax.set_xticks(range(len(e["labels"])), e["labels"], rotation=30, ha="right")
        ax.set_yticks(range(len(e["labels"])), e["labels"])
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(f"{title}: {e['recognition_rate']:.1%}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(r: dict[str, Any], impact: dict[str, list["Trial"]], train: dict[str, list["Trial"]],
                 out: Path) -> Path:
    _plot_impact(impact, out / "impact.png")
    _plot_states(train["class"], out / "states.png")
    s = r["seed_paper"]
    ev = r["holdout"] or r["cv"]
    _plot_confusions(ev, out / "confusion.png")
    where = "held-out instances" if r["holdout"] else "10-fold stratified cross-validation"
    ip = r["impact_peak_force_ratio"]
    lines = [
        "# Container class and internal state by touch (seed 000, Chitta et al.)", "",
        f"Gripper profile `{r['gripper']}`, seed {r['seed']}"
        + (f", held-out instances from seed {r['holdout_seed']}" if r["holdout_seed"] is not None else "")
        + f". {r['trials']} trials ({r['failed_trials']} failed), {r['sim_s']:.0f} s of device time in "
          f"{r['wall_s']:.0f} s of wall time. Rates below: {where}.", "",
        "| result | touchstack | seed 000 |", "|---|---|---|",
        f"| container class (Table II) | {r['class_recognition']:.1%} | {s['class_recognition']:.1%} |",
    ]
    for k, v in r["state_recognition_by_probing_force"].items():
        lines.append(f"| Odwalla state at {k} N (Table III) | {v:.1%} | "
                     f"{s['state_recognition_by_probing_force'][k]:.1%} |")
    lines += [
        f"| class + state, 11 combinations | {r['combined_recognition']:.1%} | {s['combined_recognition']:.1%} |",
        "", "## Impact on a rigid block (Fig. 6 vs Fig. 7)", "",
        f"Peak fingertip force over the probing force: switching controller **{ip['hybrid']:.2f}**, pure force "
        f"controller **{ip['force']:.2f}**.", "", "![impact](impact.png)", "",
        "## Container class (Table II)", "", _confusion_md(ev["class"]), "",
        "## Odwalla internal state at 23 N (Table IV)", "", _confusion_md(ev["state_by_force"]["23"]), "",
        "![confusion matrices](confusion.png)", "", "![states](states.png)", "",
        "## The bus loop", "",
        f"Command round trip (app → node → driver → acknowledged): median "
        f"{_fmt(r['bus_loop']['command_rtt_ms_median'])} ms, 95th percentile "
        f"{_fmt(r['bus_loop']['command_rtt_ms_p95'])} ms of wall time. Device time from the state that triggered the "
        f"switch to the next state after it: median {_fmt(r['bus_loop']['switch_latency_device_ms_median'])} ms. "
        f"Stream gaps: {r['bus_loop']['stream_gaps']}.", "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.1f}"


