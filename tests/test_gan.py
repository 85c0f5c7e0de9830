"""Lesson 05's provided code (labkit.gan): the ring toy's known answers and the figure helpers."""

import numpy as np
import pytest
import torch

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


def test_digits_are_scikit_learns_read_without_importing_it():
    from sklearn.datasets import load_digits

    from labkit.gan import core

    images, labels = core.digits()
    d = load_digits()
    assert images.dtype == np.float32 and labels.dtype == np.int64
    assert np.array_equal(images, d.images) and np.array_equal(labels, d.target)
    images[0, 0, 0] = 99  # a caller's edit does not reach the next caller
    assert core.digits()[0][0, 0, 0] == d.images[0, 0, 0]


def test_the_shipped_classifier_is_the_one_training_gives():
    from labkit.gan import core

    shipped, trained = core.trusted_classifier().state_dict(), core.train_classifier().state_dict()
    assert shipped.keys() == trained.keys()
    for k in shipped:  # float64, one thread, a fixed seed: the same weights up to summation order
        assert torch.allclose(shipped[k], trained[k], rtol=0, atol=1e-9), k
    x = core.split_digits()[2]
    assert np.array_equal(core.trusted_classifier().predict(x), core.train_classifier().predict(x))
