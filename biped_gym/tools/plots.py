"""PNG plots analogous to the paper's figures, from evaluation rows with traces.

Every function takes rows of :func:`biped_gym.tools.evaluate.evaluate` (``record=True``) and an
output path, writes one PNG with matplotlib's ``Agg`` backend (headless) and
returns the path. Missing data (e.g. no controller diagnostics for an RL
policy) leaves the corresponding curve out instead of raising.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Row = Mapping[str, Any]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _savefig(fig: Any, p: Path, dpi: int) -> None:
    """``fig.savefig`` through a temporary file and a rename (never half a PNG)."""
    from biped_gym.tools.outputs import atomic_path

    with atomic_path(p) as tmp:
        fig.savefig(tmp, dpi=dpi)


def _save(fig: Any, path: str | os.PathLike) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    _savefig(fig, p, 110)
    _plt().close(fig)
    return p


def _shade_pushes(ax: Any, row: Row) -> None:
    for push in row.get("pushes") or []:
        t0 = float(push["t_s"])
        ax.axvspan(t0, t0 + float(push["duration_s"]), color="tab:red", alpha=0.15, lw=0)


def _diag(row: Row) -> Mapping[str, Any] | None:
    d = row.get("diagnostics")
    if d and int(d.get("n_ticks", 0)) > 0:
        return d
    return None


def plot_fig3(sims: Mapping[float, Mapping[str, np.ndarray]], path: str | os.PathLike) -> Path:
    """Fig. 3: ZMP error, CoM position/velocity increments and input per R.

    Args:
        sims: ``{R: simulate_error_response(...)}`` (see ``experiments.fig3_simulation``).
        path: Output PNG.
    """
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    panels = (
        ("dp_rel", "(a) ZMP error Δp_rel [m]"),
        ("dx", "(b) CoM position increment Δx [m]"),
        ("dxd", "(c) CoM velocity increment Δẋ [m/s]"),
        ("u", "(d) control input Δẍ [m/s²]"),
    )
    t_open = None
    for r, s in sims.items():
        t = s["t"]
        t_open = t
        for ax, (key, _) in zip(axes.flat, panels, strict=True):
            ax.plot(t, s[key], label=f"R = {r:.0e}")
    if t_open is not None:
        lag = 0.15 * np.exp(-np.clip(t_open - 1.0, 0, None) / 0.05) * (t_open >= 1.0)
        axes[0, 0].plot(t_open, lag, "k--", lw=1, label="no MPC (50 ms lag only)")
    for ax, (_, title) in zip(axes.flat, panels, strict=True):
        ax.set_title(title, fontsize=10)
        ax.set_xlim(0.95, 1.4)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].axvline(1.1, color="gray", lw=0.8, ls=":")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 3 analogue: ZMP error control by the MPC (0.15 m error at t = 1 s)")
    return _save(fig, path)


def plot_fig8(row: Row, path: str | os.PathLike, reference: Row | None = None) -> Path:
    """Fig. 8: CoM tracking error (x, y, z) and body posture error around the push."""
    from biped_gym.tools.experiments import com_error

    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    ce = com_error(row, reference)
    for i, ax_name in enumerate("xyz"):
        a1.plot(ce["t"], ce["err"][:, i], label=f"CoM error {ax_name}")
    a1.set_ylabel("CoM error [m]")
    a1.set_title(f"CoM error ({ce['source']})", fontsize=10)
    tr = row["trace"]
    for i, name in enumerate(("roll", "pitch", "yaw")):
        a2.plot(tr["t"], tr["base_rpy"][:, i], label=name)
    a2.set_ylabel("posture error [rad]")
    a2.set_xlabel("t [s]")
    for ax in (a1, a2):
        _shade_pushes(ax, row)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"Fig. 8 analogue: {row.get('scenario', '')} (push shaded)")
    return _save(fig, path)


def plot_fig9(row: Row, path: str | os.PathLike) -> Path:
    """Fig. 9: reference vs measured ZMP, x and y, over the push walk."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    d = _diag(row)
    tr = row["trace"]
    for i, (ax, name) in enumerate(zip(axes, "xy", strict=True)):
        if d is not None:
            n = int(d["n_ticks"])
            ax.plot(
                d["t"][:n],
                d["zmp_ref"][:n, i],
                "k--",
                lw=1.2,
                label="reference ZMP (controller frame)",
            )
        ax.plot(tr["t"], tr["zmp"][:, i], lw=0.9, label="measured ZMP (F/T, world frame)")
        ax.set_ylabel(f"ZMP {name} [m]")
        _shade_pushes(ax, row)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"Fig. 9 analogue: ZMP tracking, {row.get('scenario', '')}")
    return _save(fig, path)


def plot_fig10(rows: Sequence[Row], path: str | os.PathLike) -> Path:
    """Fig. 10: forward CoM speed [km/h] in the fast walk, one curve per seed."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for r in rows:
        tr = r["trace"]
        v = 3.6 * tr["com_vel"][:, 0]
        peak = 3.6 * float(r.get("peak_speed_mps", math.nan))
        ax.plot(tr["t"], v, lw=0.9, label=f"seed {r.get('seed')} (peak {peak:.2f} km/h)")
    ax.axhline(6.0, color="k", ls="--", lw=1, label="command 6 km/h")
    ax.axhline(6.2, color="tab:red", ls=":", lw=1, label="paper's peak 6.2 km/h")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("forward CoM speed [km/h]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Fig. 10 analogue: fast walk with ±15 % mass/inertia error")
    return _save(fig, path)


def plot_fig12(row: Row, path: str | os.PathLike) -> Path:
    """Fig. 12: body roll and pitch [deg] on the rocking ground."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    tr = row["trace"]
    ax.plot(tr["t"], np.degrees(tr["base_rpy"][:, 0]), label="roll")
    ax.plot(tr["t"], np.degrees(tr["base_rpy"][:, 1]), label="pitch")
    for s in (-0.5, 0.5):
        ax.axhline(s, color="tab:red", ls=":", lw=1)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("body angle [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Fig. 12 analogue: body roll/pitch on the rocking ground (paper: < 0.5°)")
    return _save(fig, path)


def plot_report(
    rows: Mapping[str, Sequence[Row]],
    out_dir: str | os.PathLike,
    fig3: Mapping[float, Mapping[str, np.ndarray]] | None = None,
) -> list[Path]:
    """Write every figure whose data is present in ``rows`` to ``out_dir``.

    Returns:
        Paths of the PNGs written.
    """
    out = Path(out_dir)
    paths: list[Path] = []
    if fig3 is not None:
        paths.append(plot_fig3(fig3, out / "fig3_zmp_mpc.png"))
    ref = rows.get("flat_walk", [None])[0]
    for name in ("push_walk", "push_walk_down"):
        if rows.get(name):
            suffix = "" if name == "push_walk" else "_down"
            paths.append(plot_fig8(rows[name][0], out / f"fig8_push_error{suffix}.png", ref))
            paths.append(plot_fig9(rows[name][0], out / f"fig9_zmp_tracking{suffix}.png"))
    if rows.get("fast_walk_model_error"):
        paths.append(plot_fig10(rows["fast_walk_model_error"], out / "fig10_fast_walk_speed.png"))
    if rows.get("rocking"):
        paths.append(plot_fig12(rows["rocking"][0], out / "fig12_rocking_rpy.png"))
    return paths


# --------------------------------------------------------------------------- beyond the paper


def plot_push_map(
    maps: Mapping[str, Mapping[str, Any]],
    path: str | os.PathLike,
    *,
    dpi: int = 80,
) -> Path:
    """Polar plot of push-recovery maps (:mod:`biped_gym.tools.push_map`), one panel per map.

    Angle: push direction seen from above with the robot facing up (0° = forward at
    the top, 90° = left). Radius: the largest impulse survived [N·s]. One thin line
    per gait phase at push onset, the minimum over phases as a thick filled line;
    hollow markers are censored cells (the top of the searched range survived). All
    panels share the radial scale so maps compare at a glance.

    Args:
        maps: ``{label: map}`` from :func:`biped_gym.tools.push_map.run_push_maps`.
        path: Output PNG.
        dpi: Resolution (80 keeps the README image small).
    """
    if not maps:
        raise ValueError("maps: nothing to plot")
    plt = _plt()
    n = len(maps)
    fig, axes = plt.subplots(
        1, n, subplot_kw={"projection": "polar"}, figsize=(max(5.2, 4.6 * n), 5.4), squeeze=False
    )
    rmax = 0.0
    for m in maps.values():
        for c in m["cells"]:
            rmax = max(rmax, float(c["limit_ns"]))
    rmax = max(5.0, 1.1 * rmax)
    colors = plt.get_cmap("viridis")
    for ax, (label, m) in zip(axes[0], maps.items(), strict=True):
        cfg = m["config"]
        dirs = [float(d) for d in cfg["directions_deg"]]
        phases = [float(p) for p in cfg["phases"]]
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(1)
        th = np.radians(dirs + dirs[:1])
        for i, ph in enumerate(phases):
            found = [
                next((c for c in m["cells"] if c["direction_deg"] == d and c["phase"] == ph), None)
                for d in dirs
            ]
            cells = [c for c in found if c is not None]
            if len(cells) < len(found):
                continue
            r = [float(c["limit_ns"]) for c in cells]
            col = colors(i / max(1, len(phases) - 1) * 0.85)
            ax.plot(th, r + r[:1], lw=1.0, color=col, label=f"φ = {100 * ph:g} %")
            cens = [j for j, c in enumerate(cells) if c["censored"]]
            if cens:
                ax.plot(th[cens], [r[j] for j in cens], "o", mfc="none", color=col, ms=6)
        mins = m.get("min_over_phases_ns") or {}
        rmin = [mins.get(f"{d:g}") for d in dirs]
        if rmin and all(v is not None for v in rmin):
            rr = [float(v) for v in rmin if v is not None]
            ax.plot(th, rr + rr[:1], lw=2.2, color="black", label="min over phases")
            ax.fill(th, rr + rr[:1], color="black", alpha=0.08)
        else:
            ax.text(0, 0, "falls without a push", ha="center", va="center")
        ax.set_ylim(0, rmax)
        ax.set_xticks(np.radians(dirs))
        ax.set_xticklabels([f"{d:g}°" for d in dirs], fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        ax.set_title(f"{label}\nlargest impulse survived [N·s]", fontsize=10, pad=16)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="lower center",
        ncol=len(labels),
        fontsize=7,
        frameon=False,
        bbox_to_anchor=(0.5, 0.06),
    )
    first = next(iter(maps.values()))["config"]
    fig.text(
        0.5,
        0.01,
        f"{first['duration_s']:g} s horizontal push on the waist in step {first['step_index']} "
        "(0° forward, 90° left; φ: gait phase at onset; "
        f"criterion: {first.get('criterion', 'walk')})",
        fontsize=8,
        ha="center",
        va="bottom",
    )
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout(rect=(0, 0.11, 1, 0.95))
    _savefig(fig, p, dpi)
    plt.close(fig)
    return p


def plot_robustness(summary: Mapping[str, Any], path: str | os.PathLike, *, dpi: int = 80) -> Path:
    """Bar chart of a robustness sweep (:mod:`biped_gym.tools.robustness`).

    Left: the failures by cause (count). Right: the success rate [%] by drawn terrain
    kind (blue) and by largest horizontal push impulse (orange), each bar labelled
    with ``successes/episodes``.

    Args:
        summary: :func:`biped_gym.tools.robustness.summarize_sweep` output.
        path: Output PNG.
        dpi: Resolution.
    """
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6), gridspec_kw={"width_ratios": [1, 1.8]})
    causes = summary.get("failure_causes") or {}
    if causes:
        names = list(causes)
        a1.barh(names, [causes[k] for k in names], color="tab:red")
        a1.invert_yaxis()
        for i, k in enumerate(names):
            a1.text(causes[k], i, f" {causes[k]}", va="center", fontsize=8)
    else:
        a1.text(0.5, 0.5, "no failures", ha="center", va="center", transform=a1.transAxes)
    a1.set_xlabel("failed episodes")
    a1.set_title(f"failures by cause ({summary.get('failures', 0)} of {summary.get('episodes')})")
    labels, rates, texts, cols = [], [], [], []
    for group, color in (("terrain", "tab:blue"), ("push_impulse", "tab:orange")):
        for key, g in (summary.get("by", {}).get(group) or {}).items():
            labels.append(key if group == "terrain" else f"push {key}")
            rates.append(100.0 * g["success_rate"])
            texts.append(f"{g['success']}/{g['episodes']}")
            cols.append(color)
    if labels:
        x = np.arange(len(labels))
        a2.bar(x, rates, color=cols)
        for i, t in enumerate(texts):
            a2.text(i, rates[i] + 1, t, ha="center", fontsize=8)
        a2.set_xticks(x)
        a2.set_xticklabels(labels, rotation=20, fontsize=8)
    a2.set_ylim(0, 110)
    a2.set_ylabel("success rate [%]")
    rate = summary.get("success_rate", math.nan)
    a2.set_title(f"success rate (overall {100 * rate:.0f} %)")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    _savefig(fig, p, dpi)
    plt.close(fig)
    return p


__all__ = [
    "plot_fig3",
    "plot_fig8",
    "plot_fig9",
    "plot_fig10",
    "plot_fig12",
    "plot_push_map",
    "plot_report",
    "plot_robustness",
]
