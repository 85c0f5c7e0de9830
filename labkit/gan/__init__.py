"""Lesson 05 (a GAN on real digit images): the data and the trusted digit classifier (``core``), the toy with
a known answer (``toy``: ten Gaussians on a ring and their exact judge), the figures (``plots``).
Ships to students, so it holds no exercise solution; imports nothing from the grader.
"""

from labkit.gan.core import (
    PIXEL_MAX,
    SIDE,
    DigitClassifier,
    GANConfig,
    digits,
    split_digits,
    to_pixels,
    to_unit,
    trusted_classifier,
)
from labkit.gan.plots import plot_class_shares, plot_digits, plot_grid, plot_losses, plot_scores
from labkit.gan.toy import RingJudge, plot_ring, point_mass_distance, ring_centres, ring_mixture
