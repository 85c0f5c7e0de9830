"""Judge-side statistics for spies of random draws: is what a spy counted what the card's distribution gives?

A spy that counts random draws (which pairs a planner replayed, which words a sampler drew) is judged against the
distribution the card names by the mean and variance of each count under that distribution: a correct draw stays
within a few standard deviations everywhere, a biased one (frequency-weighted instead of uniform, one value
favoured) leaves a cell far out. Keep ``z`` large (5–6): the verdict must not depend on the run's seed.
"""

from __future__ import annotations

import numpy as np

from labkit.grader.judging.checks import note_margin


def counts_within(counts, expected, variance, z: float = 6.0, min_expected: float = 5.0):
    """Are ``counts`` (any shape) within ``z`` standard deviations of the ``expected`` counts, cell by cell?
    ``variance``: each cell's variance under the card's draw. Cells expected fewer than ``min_expected`` times are
    not tested (too few draws for a normal approximation). Returns ``(passed, index of the worst cell, its z)``:
    ``ok, (s, a), z = counts_within(picks, mean, var)`` → "pair (3, 1) replayed 40 times, 12.5 ± 3.1 expected"."""
    counts, expected = np.asarray(counts, dtype=np.float64), np.asarray(expected, dtype=np.float64)
    sd = np.sqrt(np.maximum(np.asarray(variance, dtype=np.float64), 1e-12))
    score = np.where(expected >= min_expected, np.abs(counts - expected) / sd, 0.0)
    score = np.where(np.isnan(score), np.inf, score)  # a count that is not a number is as far off as it gets
    worst = np.unravel_index(int(np.argmax(score)), score.shape)
    note_margin((z - float(score[worst])) / z)  # the check's margin: the share of z the worst cell left unused
    return bool(score[worst] <= z), tuple(int(i) for i in worst), float(score[worst])


__all__ = ["counts_within"]
