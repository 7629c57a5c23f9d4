"""Reproduce the paper's Figure 3 (ZMP MPC alone) and save ``fig3.png``.

Usage: ``python scripts/plot_fig3.py [--out fig3.png] [--paper]`` (``--paper``:
no terminal cost, the paper's eq. 9 as written).
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from biped_gym.controllers.zmp_mpc import ZmpMpc, simulate_error_response  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="fig3.png")
    ap.add_argument("--paper", action="store_true", help="no terminal cost (eq. 9 as written)")
    args = ap.parse_args()
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(7, 9))
    keys = ("dp_rel", "dx", "dxd", "u")
    labels = ("Δp_rel [m]", "Δx [m]", "Δẋ [m/s]", "u = Δẍ [m/s²]")
    rec = simulate_error_response(None)
    axes[0].plot(rec["t"], rec["dp_rel"], "k:", label="sensor lag only")
    for r in (1e-2, 1e-4, 1e-6, 1e-8):
        mpc = ZmpMpc(com_height_m=0.685, R=r, terminal_cost=not args.paper)
        rec = simulate_error_response(mpc)
        for ax, k in zip(axes, keys, strict=True):
            ax.plot(rec["t"], rec[k], label=f"R={r:g}")
    for ax, lab in zip(axes, labels, strict=True):
        ax.set_ylabel(lab)
        ax.grid(True)
    axes[0].legend()
    axes[-1].set_xlabel("t [s]")
    axes[0].set_xlim(0.9, 2.0)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
