"""Lesson 06's figures and tables: loss curves, the 2-D map of chosen words, small HTML tables."""

from __future__ import annotations

import html

import numpy as np


def plot_losses(curves: dict, ax=None, title: str = "Training loss per epoch"):
    """One line per run: ``{"label": losses per epoch}``."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.2))
    for label, losses in curves.items():
        losses = np.asarray(losses, dtype=float)
        ax.plot(np.arange(1, len(losses) + 1), losses, marker="o", ms=3, label=label)
    ax.set_xlabel("epoch")
    ax.set_ylabel("mean SGNS loss")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return ax


def plot_map(points, words, groups=None, ax=None, title: str = "t-SNE map of chosen words"):
    """Words at their 2-D positions (e.g. t-SNE of their vectors), coloured by group."""
    import matplotlib.pyplot as plt

    points = np.asarray(points, dtype=float)
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 5.5))
    groups = list(groups) if groups is not None else [""] * len(words)
    names = list(dict.fromkeys(groups))
    colours = plt.get_cmap("tab10")
    for g, name in enumerate(names):
        idx = [i for i, x in enumerate(groups) if x == name]
        ax.scatter(points[idx, 0], points[idx, 1], s=18, color=colours(g % 10), label=name or None)
        for i in idx:
            ax.annotate(words[i], points[i], fontsize=8, xytext=(3, 2), textcoords="offset points")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title)
    if any(names):
        ax.legend(fontsize=8, loc="best")
    return ax


def table_html(rows: list[dict], caption: str = "") -> str:
    """A list of dicts (same keys) as an HTML table; floats with 3 significant digits."""

    def cell(v):
        return f"{v:.3g}" if isinstance(v, float) else html.escape(str(v))

    head = "".join(f"<th>{html.escape(str(k))}</th>" for k in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in r.values()) + "</tr>" for r in rows)
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
