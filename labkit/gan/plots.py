"""Lesson 05's figures: sample grids, the two losses and D's outputs, scores over training, class shares."""

from __future__ import annotations

import numpy as np


def plot_grid(grid, ax=None, title: str | None = None, block: int = 8):
    """One tiled image (e.g. ``sample_grid``'s grid, pixel values 0–16) in grey, ink dark, with thin lines
    between the ``block`` × ``block`` images (the digits touch their top and bottom edges)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(3.2, 3.2))
    grid = np.asarray(grid)
    ax.imshow(grid, cmap="gray_r", vmin=0, vmax=16, interpolation="nearest")
    for k in range(block, grid.shape[0], block):
        ax.axhline(k - 0.5, color="tab:blue", lw=0.6, alpha=0.5)
    for k in range(block, grid.shape[1], block):
        ax.axvline(k - 0.5, color="tab:blue", lw=0.6, alpha=0.5)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=10)
    return ax


def plot_digits(images, cols: int = 10, title: str | None = None, size: float = 0.4):
    """Images (N, 8, 8) in pixels 0–16, one small panel each, ``cols`` panels to a row (the real digits of
    section 3; the lesson's own tiling of a grid into one image is exercise 5)."""
    import matplotlib.pyplot as plt

    images = np.asarray(images)
    rows = -(-len(images) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(size * cols, size * rows), squeeze=False)
    for k, ax in enumerate(axes.ravel()):
        if k < len(images):
            ax.imshow(images[k], cmap="gray_r", vmin=0, vmax=16, interpolation="nearest")
        ax.set_axis_off()
    if title:
        fig.suptitle(title, fontsize=10)
    return axes


def plot_losses(history: dict, axes=None, title: str = ""):
    """Left: the two losses per step (smoothed); right: D's mean output on real and on generated images."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 3.3))

    def smooth(v, k=25):
        v = np.asarray(v, dtype=float)
        return np.convolve(v, np.ones(k) / k, mode="valid") if len(v) > k else v

    for key, label in (("d_loss", "discriminator loss $L_D$"), ("g_loss", "generator loss $L_G$")):
        axes[0].plot(smooth(history[key]), label=label)
    axes[0].set(xlabel="step", ylabel="loss (moving average)", title=f"{title} losses".strip())
    for key, label in (("d_real", "D(x), real"), ("d_fake", "D(G(z)), generated")):
        axes[1].plot(smooth(history[key]), label=label)
    axes[1].axhline(0.5, color="k", lw=0.8, ls="--")
    axes[1].set(xlabel="step", ylabel="mean D output", ylim=(0, 1), title=f"{title} discriminator outputs".strip())
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend()
    return axes


def plot_scores(curves: dict, real_fid: float, axes=None):
    """Fréchet distance (log scale, with the real-vs-real floor) and class coverage against training step;
    ``curves``: ``{name: {"step": [...], "fid": [...], "coverage": [...]}}``."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 3.3))
    for name, c in curves.items():
        axes[0].semilogy(c["step"], c["fid"], marker="o", label=name)
        axes[1].plot(c["step"], c["coverage"], marker="o", label=name)
    axes[0].axhline(real_fid, color="k", ls="--", lw=1, label="real vs held-out real")
    axes[0].set(xlabel="step", ylabel="Fréchet distance (log)", title="sample quality: Fréchet distance")
    axes[1].set(xlabel="step", ylabel="classes covered", ylim=(0, 10.5), title="diversity: class coverage")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    return axes


def plot_class_shares(shares: dict, ax=None, title: str = "predicted class of the samples"):
    """Bars of each class's share of the samples, one group per run (``{name: (10,) shares}``)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3))
    width = 0.8 / max(1, len(shares))
    for i, (name, s) in enumerate(shares.items()):
        ax.bar(np.arange(10) + (i - (len(shares) - 1) / 2) * width, np.asarray(s), width, label=name)
    ax.axhline(0.1, color="k", ls="--", lw=0.8)
    ax.set(xticks=range(10), xlabel="digit (trusted classifier)", ylabel="share of samples", title=title)
    ax.legend()
    return ax
