"""Figures and the inline video of lesson 02 (provided code)."""

from __future__ import annotations

import base64
import os
import tempfile

import numpy as np

from labkit.humanoid.robot import JOINT_NAMES, RIGHT_LEG_PLOT


def plot_right_leg(t_expert: np.ndarray, q_expert: np.ndarray, fits: dict, title: str):
    """The lab's figures: the five right-leg joints (degrees) of the expert and of each fit.

    fits: {label: (t, q)} with q (len(t), 20) in rad. Returns the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(RIGHT_LEG_PLOT), 1, figsize=(7, 9), sharex=True)
    for ax, name in zip(axes, RIGHT_LEG_PLOT):
        j = JOINT_NAMES.index(name)
        ax.plot(t_expert, np.degrees(q_expert[:, j]), "k.", ms=3, label="expert (8 ms samples)")
        for label, (t, q) in fits.items():
            ax.plot(t, np.degrees(np.asarray(q)[:, j]), lw=1.5, label=label)
        ax.set_ylabel(f"{name}\n(deg)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("time in the gait cycle (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_error_vs_time(curves: dict, target_rmse: float, title: str):
    """Held-out RMSE (deg, log scale) against training seconds; curves: {label: [(s, rmse), ...]}."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, points in curves.items():
        s, e = zip(*sorted(points))
        ax.plot(s, e, "o-", label=label)
    ax.axhline(target_rmse, color="gray", ls="--", label=f"goal {target_rmse}°")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("training time (s, wall clock)")
    ax.set_ylabel("held-out RMSE (deg)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def video_html(frames: list, fps: float, width: int = 480):
    """An inline HTML5 video of RGB frames (H.264 through imageio's bundled ffmpeg)."""
    from IPython.display import HTML

    from labkit.humanoid.sim import save_video

    with tempfile.TemporaryDirectory() as tmp:
        path = save_video(frames, os.path.join(tmp, "walk.mp4"), fps)
        data = base64.b64encode(open(path, "rb").read()).decode()
    return HTML(
        f'<video width="{width}" controls loop autoplay muted>'
        f'<source src="data:video/mp4;base64,{data}" type="video/mp4"></video>'
    )


def plot_survival(table: dict, n_pushes: int, title: str = "Survival under random pushes"):
    """Survival (share of the pushes) against expert labels; table: {walker: [(labels, share), ...]}.
    A walker with one point (the expert, the time-indexed gait) is a marker."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for label, points in table.items():
        n, s = zip(*sorted(points))
        ax.plot(np.maximum(n, 1), s, "o-" if len(n) > 1 else "s", label=label)
    ax.axhline(0.9, color="gray", ls="--", lw=1, label="90 %")
    ax.set_xscale("log")
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("expert labels (state, action pairs)")
    ax.set_ylabel(f"survival ({n_pushes} pushes)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_survival_seeds(tables: list, ceilings: dict, n_pushes: int, title: str = "Survival under random pushes"):
    """Survival against expert labels, mean ± standard error over seeds: tables = one
    {walker: [(labels, share), ...]} per seed (same walkers, same points); ceilings = {name: share} of
    the walkers that do not learn (the stabilised expert, the time-indexed cycle), drawn as lines."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, (labels, mean, se) in survival_stats(tables).items():
        ax.errorbar(
            np.maximum(labels, 1), mean, yerr=se, fmt="o-", capsize=3, label=f"{name} (± s.e., {len(tables)} seeds)"
        )
    for (name, share), ls in zip(ceilings.items(), ("--", ":", "-.")):
        ax.axhline(share, color="gray", ls=ls, lw=1.2, label=f"{name}: {share:.0%}")
    ax.set_xscale("log")
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("expert labels (state, action pairs)")
    ax.set_ylabel(f"survival ({n_pushes} test pushes)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def survival_stats(tables: list) -> dict:
    """{walker: (mean labels, mean survival, standard error over seeds)} of per-seed survival tables
    (the standard error is 0 for one seed)."""
    out = {}
    for name in tables[0]:
        labels = np.array([[n for n, _ in t[name]] for t in tables], float)
        rates = np.array([[s for _, s in t[name]] for t in tables], float)
        se = rates.std(0, ddof=1) / np.sqrt(len(tables)) if len(tables) > 1 else np.zeros(rates.shape[1])
        out[name] = (labels.mean(0), rates.mean(0), se)
    return out
