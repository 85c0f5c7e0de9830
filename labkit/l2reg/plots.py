"""Lesson 01's figures and tables: cost curves, datasets, decision regions, the results table."""

from __future__ import annotations

import html
from typing import Sequence

import numpy as np

from labkit.l2reg.core import Dataset, Grid, Stack, label


# ---------------------------------------------------------------- plots and tables (the lab's figures)
def _colour(lam: float, lams: Sequence[float]) -> str:
    import matplotlib.pyplot as plt

    return plt.cm.viridis(0.85 * sorted(lams).index(lam) / max(1, len(lams) - 1))


def plot_costs(costs: np.ndarray, stack: Stack, axes=None):
    """Cost convergence (the lab's Figures 1 and 4): per-epoch training cost, one panel per dataset."""
    import matplotlib.pyplot as plt

    costs = np.asarray(costs)
    kinds = list(dict.fromkeys(stack.kinds))
    if axes is None:
        _, axes = plt.subplots(1, len(kinds), figsize=(5 * len(kinds), 3.6), squeeze=False)
        axes = axes[0]
    for ax, kind in zip(axes, kinds):
        for k in (k for k, kd in enumerate(stack.kinds) if kd == kind):
            ax.semilogy(
                np.arange(1, len(costs) + 1),
                costs[:, k],
                color=_colour(stack.lams[k], stack.lams),
                label=f"λ = {stack.lams[k]:g}",
            )
        ax.set(title=f"{kind}: cost convergence", xlabel="epoch", ylabel="cost J (BCE + J_L2)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    return axes


def _true_boundary(ax, kind: str, box: float) -> None:
    style = dict(color="k", lw=1, ls="--", alpha=0.6)
    if kind == "gtz":
        far = 2 * box  # past the axes' limits, which clip it
        ax.plot([-far, far], [far, -far], **style)
    else:
        ax.axhline(0, **style)
        ax.axvline(0, **style)


def plot_dataset(ds: Dataset, ax=None, box: float = 10.0, title: str | None = None):
    """The training set (the lab's Figures 2 and 5): noisy inputs coloured by their (clean) label;
    circled points sit on the wrong side of the true boundary (dashed), i.e. noise to be ignored."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(4.2, 4.2))
    x, y = ds.x.numpy(), ds.y.numpy()
    ax.scatter(x[:, 0], x[:, 1], c=y, cmap="coolwarm", vmin=0, vmax=1, s=18, edgecolors="k", linewidths=0.3)
    wrong = label(ds.kind, x) != y
    ax.scatter(x[wrong, 0], x[wrong, 1], s=80, facecolors="none", edgecolors="k", linewidths=1)
    _true_boundary(ax, ds.kind, box)
    ax.set(
        xlim=(-box - 2, box + 2),
        ylim=(-box - 2, box + 2),
        aspect="equal",
        xlabel="x0",
        ylabel="x1",
        title=title or f"{ds.kind}: {len(y)} points, {int(wrong.sum())} across the boundary",
    )
    return ax


def plot_decision_regions(
    probs: np.ndarray,
    grid: Grid,
    stack: Stack,
    datasets: dict[str, Dataset],
    box: float = 10.0,
    suptitle: str | None = None,
):
    """Decision regions (the lab's Figures 3 and 6): P(y=1) as filled contours, one row per dataset and
    one column per λ, with the training points and the true boundary (dashed) on top.

    ``probs``: (K, side²) probabilities of the K models of ``stack`` on ``grid.x``.
    """
    import matplotlib.pyplot as plt

    probs = np.asarray(probs)
    kinds, lams = list(dict.fromkeys(stack.kinds)), list(dict.fromkeys(stack.lams))
    fig, axes = plt.subplots(len(kinds), len(lams), figsize=(3.6 * len(lams), 3.5 * len(kinds)), squeeze=False)
    for k, (kind, lam) in enumerate(zip(stack.kinds, stack.lams)):
        ax = axes[kinds.index(kind), lams.index(lam)]
        field = probs[k].reshape(grid.side, grid.side)
        ax.contourf(grid.xs, grid.xs, field, levels=np.linspace(0, 1, 11), cmap="coolwarm", alpha=0.75)
        ax.contour(grid.xs, grid.xs, field, levels=[0.5], colors="k", linewidths=1.5)
        ds = datasets[kind]
        ax.scatter(
            ds.x[:, 0], ds.x[:, 1], c=ds.y, cmap="coolwarm", vmin=0, vmax=1, s=10, edgecolors="k", linewidths=0.3
        )
        _true_boundary(ax, kind, box)
        ax.set(xlim=(-box, box), ylim=(-box, box), aspect="equal", title=f"{kind}, λ = {lam:g}")
    if suptitle:
        fig.suptitle(suptitle)
    fig.tight_layout()
    return fig


def results_table_html(rows: Sequence[dict], caption: str | None = None, digits: int = 4) -> str:
    """An HTML table of ``rows`` (dicts with the same keys, in order); floats shown with ``digits`` digits."""
    if not rows:
        return "<table></table>"
    cols = list(rows[0])

    def fmt(v):
        return f"{v:.{digits}g}" if isinstance(v, float) else str(v)

    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(fmt(r[c]))}</td>" for c in cols) + "</tr>" for r in rows)
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
