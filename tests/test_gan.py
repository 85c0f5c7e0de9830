"""Lesson 05's provided code (labkit.gan): the ring toy's known answers and the figure helpers."""

import numpy as np
import pytest

from labkit import gan


def test_ring_mixture_draws_points_of_every_mode():
    points, modes = gan.ring_mixture(2000, np.random.default_rng(0))
    assert points.shape == (2000, 2) and points.dtype == np.float32 and modes.dtype == np.int64
    assert set(modes.tolist()) == set(range(gan.toy.RING_MODES))
    assert (gan.RingJudge().predict(points) == modes).mean() > 0.999  # σ = 0.1 against a spacing of about 1.24


def test_ring_judge_is_exact_on_the_centres():
    judge = gan.RingJudge()
    assert judge.predict(gan.ring_centres()).tolist() == list(range(gan.toy.RING_MODES))
    assert judge.features(np.zeros((3, 2), dtype=np.float32)).dtype == np.float64


def _frechet(f1, f2):
    from scipy import linalg

    s1, s2 = np.cov(f1, rowvar=False), np.cov(f2, rowvar=False)
    cross = np.trace(linalg.sqrtm(s1 @ s2)).real  # 0 for a point mass (its covariance is 0)
    return float(((f1.mean(0) - f2.mean(0)) ** 2).sum() + np.trace(s1) + np.trace(s2) - 2 * cross)


def test_point_mass_distance_matches_a_large_sample():
    points, _ = gan.ring_mixture(200_000, np.random.default_rng(1))
    mass = np.repeat(gan.ring_centres()[:1], 1000, axis=0)
    d, mean_term = gan.point_mass_distance()
    assert mean_term == pytest.approx(gan.toy.RING_RADIUS**2)
    assert _frechet(mass, points.astype(np.float64)) == pytest.approx(d, rel=2e-2)


def test_figure_helpers_draw(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    images, _ = gan.digits()
    axes = gan.plot_digits(images[:12], cols=5, title="digits")
    assert axes.shape == (3, 5)
    gan.plot_ring(gan.ring_mixture(50, np.random.default_rng(2))[0], title="ring")
    plt.close("all")
