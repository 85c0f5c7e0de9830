"""A toy with a known answer for lesson 05: a mixture of ten 2-D Gaussians on a ring.

Each mode stands for one digit class: :class:`RingJudge` is to the toy what the trusted classifier is to
the digits (``features`` and ``predict``, so the lesson's ``sample_quality`` scores toy samples as it
scores digits), except that here the judge is exact — it knows the modes. Two answers are known in
closed form: the real mixture covers all ten modes with a share of about 1/10 each, and a generator that
puts every sample on one centre (a point mass, the extreme of mode collapse) has the Fréchet distance
:func:`point_mass_distance` to the mixture, half of it in the mean term.
"""

from __future__ import annotations

import numpy as np

RING_MODES = 10  # as many modes as digits
RING_RADIUS = 2.0
RING_STD = 0.1


def ring_centres(modes: int = RING_MODES, radius: float = RING_RADIUS) -> np.ndarray:
    """(modes, 2) float64: the centres, equally spaced on a circle of ``radius`` about the origin."""
    angle = 2 * np.pi * np.arange(modes) / modes
    return radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)


def ring_mixture(
    n: int, rng: np.random.Generator, modes: int = RING_MODES, radius: float = RING_RADIUS, std: float = RING_STD
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points of the mixture (equal weights): (points (n, 2) float32, their modes (n,) int64)."""
    labels = rng.integers(modes, size=n)
    points = ring_centres(modes, radius)[labels] + std * rng.normal(size=(n, 2))
    return points.astype(np.float32), labels.astype(np.int64)


def point_mass_distance(radius: float = RING_RADIUS, std: float = RING_STD) -> tuple[float, float]:
    """(d_F², its mean term) between a point mass on one centre and the mixture, in closed form.

    The mixture's mean is the origin and its covariance (r²/2 + σ²)·I (equally spaced centres, ≥ 3 of
    them); a point mass has covariance 0, so d_F² = r² + tr Σ = r² + (r² + 2σ²), and the mean term is r²."""
    return 2 * radius**2 + 2 * std**2, radius**2


class RingJudge:
    """The toy's exact judge, with the trusted classifier's interface: ``features`` are the points
    themselves (float64), ``predict`` the index of the nearest centre (int64)."""

    def __init__(self, modes: int = RING_MODES, radius: float = RING_RADIUS):
        self.centres = ring_centres(modes, radius)

    def features(self, points) -> np.ndarray:
        return np.asarray(points, dtype=np.float64).reshape(-1, 2)

    def predict(self, points) -> np.ndarray:
        d = ((self.features(points)[:, None, :] - self.centres[None]) ** 2).sum(-1)
        return d.argmin(axis=1).astype(np.int64)


def plot_ring(points, ax=None, title: str | None = None, real=None):
    """Generated points over the mixture's centres (and, when given, a light cloud of real points)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(3.4, 3.4))
    if real is not None:
        ax.scatter(*np.asarray(real)[:, :2].T, s=3, c="0.8", label="real")
    ax.scatter(*np.asarray(points)[:, :2].T, s=3, c="tab:blue", alpha=0.6, label="generated")
    ax.scatter(*ring_centres().T, marker="x", c="k", s=30, label="centres")
    lim = 1.5 * RING_RADIUS
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), aspect="equal", xticks=[], yticks=[])
    if title:
        ax.set_title(title, fontsize=10)
    return ax
