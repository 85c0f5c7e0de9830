"""Lesson 04's figures: learning curves with error bars, model errors, compounding error, Dyna.

Every function draws on ``ax`` (a new figure when None), titles it, and returns the figure, so a
notebook cell is one call. On linear axes error bars are mean ± one standard deviation over seeds
(the legend says how many), the convention of the CS285 homework plots; on log axes (model error,
Dyna steps) they are the median and the 25–75 % range, which a log axis can show.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np


def _axes(ax, figsize=(6.4, 4.0)):
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
    return ax.figure, ax


def _mean_std(values) -> tuple[np.ndarray, np.ndarray, int]:
    arr = np.atleast_2d(np.asarray(values, dtype=np.float64))
    return arr.mean(axis=0), arr.std(axis=0), arr.shape[0]


def _quartiles(values) -> tuple[np.ndarray, np.ndarray, int]:
    """Median and the (lower, upper) distances to the 25th/75th percentiles: error bars for log axes."""
    arr = np.atleast_2d(np.asarray(values, dtype=np.float64))
    q25, q50, q75 = np.percentile(arr, [25, 50, 75], axis=0)
    return q50, np.stack([q50 - q25, q75 - q50]), arr.shape[0]


def plot_learning_curves(
    curves: Mapping[str, tuple[Sequence, Sequence]],
    target: float | None = None,
    reference: Mapping[str, float] | None = None,
    ax=None,
    xlabel: str = "real environment steps",
    ylabel: str = "mean evaluation return",
    title: str = "Model-based RL on Pendulum-v1",
):
    """One curve per method: ``curves[name] = (x (k,), returns (n_seeds, k))`` as mean ± std error bars.

    ``target`` draws a dashed goal line (e.g. −200); ``reference`` draws named horizontal lines
    (e.g. the expert's return).
    """
    fig, ax = _axes(ax)
    for name, (x, returns) in curves.items():
        mean, std, n = _mean_std(returns)
        ax.errorbar(np.asarray(x), mean, yerr=std, marker="o", capsize=3, label=f"{name} ({n} seed{'s' * (n > 1)})")
    if target is not None:
        ax.axhline(target, color="k", linestyle="--", linewidth=1, label=f"target {target:g}")
    for i, (name, value) in enumerate((reference or {}).items()):
        ax.axhline(value, color=f"C{len(curves) + i}", linestyle=":", linewidth=1.5, label=name)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def plot_prediction_error(
    horizons: Sequence[int],
    errors: Mapping[str, Sequence],
    ax=None,
    title: str = "Open-loop prediction error of the learned model",
):
    """Error vs prediction horizon, log scale: ``errors[name]`` is (k,) or (n_starts, k).

    Median over starts with 25–75 % bars (a log axis cannot show mean − std when std > mean).
    """
    fig, ax = _axes(ax)
    for name, err in errors.items():
        median, bars, n = _quartiles(err)
        ax.errorbar(
            np.asarray(horizons),
            median,
            yerr=bars,
            marker="o",
            capsize=3,
            label=f"{name} (median, 25–75 % of {n} starts)",
        )
    ax.set_yscale("log")
    ax.set(xlabel="steps predicted open loop", ylabel="RMSE against the simulator", title=title)
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return fig


def plot_open_loop(
    true_traj: np.ndarray,
    predicted: Mapping[str, np.ndarray],
    dim_names: Sequence[str] = ("cos θ", "sin θ", "θ̇"),
    title: str = "Open-loop rollout vs simulator",
):
    """One panel per state dimension: the simulator's trajectory (T, d) and each model's prediction (T, d)."""
    true_traj = np.asarray(true_traj)
    dims = true_traj.shape[1]
    fig, axes = plt.subplots(1, dims, figsize=(4.0 * dims, 3.2), squeeze=False)
    for d, ax in enumerate(axes[0]):
        ax.plot(true_traj[:, d], color="k", linewidth=2, label="simulator")
        for name, traj in predicted.items():
            ax.plot(np.asarray(traj)[:, d], linestyle="--", label=name)
        ax.set(xlabel="step", title=dim_names[d] if d < len(dim_names) else f"x[{d}]")
        ax.grid(alpha=0.3)
    axes[0][0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_imitation_curves(
    curves: Mapping[str, tuple[Sequence, Sequence]],
    threshold: float | None = 0.9,
    ax=None,
    title: str = "Behavioural cloning vs DAgger",
):
    """Normalised return vs expert labels: ``curves[name] = (labels (k,), normalised (n_seeds, k))``.

    The expert (1) and the random policy (0) are drawn as lines; ``threshold`` as a dashed one.
    """
    fig, ax = _axes(ax)
    for name, (labels, values) in curves.items():
        mean, std, n = _mean_std(values)
        ax.errorbar(
            np.asarray(labels), mean, yerr=std, marker="o", capsize=3, label=f"{name} ({n} seed{'s' * (n > 1)})"
        )
    ax.axhline(1.0, color="g", linewidth=1.5, label="expert")
    ax.axhline(0.0, color="r", linewidth=1.5, label="random policy")
    if threshold is not None:
        ax.axhline(threshold, color="k", linestyle="--", linewidth=1, label=f"{threshold:.0%} of the expert")
    ax.set(xlabel="expert labels", ylabel="normalised return (R − R_rand)/(R_exp − R_rand)", title=title)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def pendulum_phase(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(θ, θ̇) of Pendulum observations (..., 3); θ in [-π, π] with 0 upright."""
    obs = np.asarray(obs)
    return np.arctan2(obs[..., 1], obs[..., 0]), obs[..., 2]


def plot_compounding_error(
    demos: np.ndarray,
    learner: np.ndarray,
    learner_name: str = "BC policy",
    demo_alive: np.ndarray | None = None,
    learner_alive: np.ndarray | None = None,
    ax=None,
    title: str = "Compounding error: the learner drifts off the demonstrations",
):
    """Pendulum phase portrait: expert demonstrations (n, T, 3) in grey, learner trajectories in colour.

    Angles jump at ±π (the bottom); those wraps are not drawn as lines. Circles mark the starts.
    """
    fig, ax = _axes(ax, figsize=(6.4, 4.8))

    def draw(trajs, alive, **style):
        for i, traj in enumerate(np.asarray(trajs)):
            if alive is not None:
                traj = traj[np.asarray(alive)[i]]
            theta, theta_dot = pendulum_phase(traj)
            theta = theta.copy()
            theta[1:][np.abs(np.diff(theta)) > np.pi] = np.nan  # break the line at ±π wraps
            (line,) = ax.plot(theta, theta_dot, **style)
            ax.plot(theta[:1], theta_dot[:1], "o", color=line.get_color(), markersize=4)
            style.pop("label", None)

    draw(demos, demo_alive, color="0.55", linewidth=1, label="expert demonstrations")
    draw(learner, learner_alive, color="C3", linewidth=1.3, label=learner_name)
    ax.axvline(0, color="g", linewidth=0.8)
    ax.set(xlabel="θ (0 = upright, ±π = hanging)", ylabel="θ̇", title=title, xlim=(-np.pi, np.pi))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    return fig


def plot_dyna(
    steps_per_episode: Mapping[str, Sequence],
    optimum: int | None = None,
    ax=None,
    title: str = "Dyna-Q on the Dyna Maze",
):
    """Steps per episode vs episode: ``steps_per_episode[name]`` is (n_seeds, episodes); median, 25–75 % band."""
    fig, ax = _axes(ax)
    for name, steps in steps_per_episode.items():
        median, bars, n = _quartiles(steps)
        episodes = np.arange(1, len(median) + 1)
        ax.plot(episodes, median, label=f"{name} (median of {n} seed{'s' * (n > 1)})")
        ax.fill_between(episodes, median - bars[0], median + bars[1], alpha=0.2)
    if optimum is not None:
        ax.axhline(optimum, color="k", linestyle="--", linewidth=1, label=f"shortest path ({optimum})")
    ax.set_yscale("log")
    ax.set(xlabel="episode", ylabel="steps per episode", title=title)
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return fig
