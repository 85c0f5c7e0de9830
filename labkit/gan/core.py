"""The data and the trusted judge of lesson 05.

* :func:`digits` — scikit-learn's bundled 8×8 handwritten digits (1 797 images, pixel values 0–16),
  shipped inside the scikit-learn wheel: nothing is downloaded.
* :func:`trusted_classifier` — a small digit classifier (64 → 64 → 32 → 10) trained deterministically on
  the first 1 500 images at first use (float64, one thread, a fixed seed: a second or two, then cached in
  the process). Its 32-unit penultimate layer is the feature space of the lesson's Fréchet distance, its
  predictions the class coverage. It is the lesson's stand-in for the Inception network of the FID:
  small, but it knows digits, and it is the same network in the student's kernel and in the grader.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

SIDE = 8  # images are SIDE × SIDE
PIXEL_MAX = 16.0  # the dataset's pixel scale: 0 (background) … 16 (ink)
N_CLASSIFIER_TRAIN = 1500


@dataclass(frozen=True)
class GANConfig:
    """The GAN's sizes and optimiser settings (the lesson's defaults; the parameters cell overrides)."""

    z_dim: int = 16
    hidden: int = 128
    batch_size: int = 64
    lr_g: float = 1e-3
    lr_d: float = 1e-3
    betas: tuple = (0.5, 0.999)


def digits() -> tuple[np.ndarray, np.ndarray]:
    """All 1 797 digits: images (N, 8, 8) float32 in [0, 16] and labels (N,) int64, in the file's order
    (fresh copies: the caller may change them)."""
    images, labels = _digits()
    return images.copy(), labels.copy()


@functools.lru_cache(maxsize=1)
def _digits() -> tuple[np.ndarray, np.ndarray]:
    """scikit-learn's digits file, read without importing scikit-learn (a second per kernel, paid by every
    graded notebook); ``load_digits`` where the file is not where that version keeps it."""
    import importlib.util

    spec = importlib.util.find_spec("sklearn")
    path = Path(spec.submodule_search_locations[0]) / "datasets" / "data" / "digits.csv.gz" if spec else None
    if path is not None and path.exists():
        data = np.loadtxt(path, delimiter=",")
        return data[:, :-1].reshape(-1, SIDE, SIDE).astype(np.float32), data[:, -1].astype(np.int64)
    from sklearn.datasets import load_digits

    d = load_digits()
    return d.images.astype(np.float32), d.target.astype(np.int64)


def to_unit(images) -> torch.Tensor:
    """Pixels [0, 16] (any shape ending in 8 × 8, or 64) → flat vectors in [−1, 1] (N, 64), float32: the
    range of the generator's tanh output."""
    x = torch.as_tensor(np.asarray(images, dtype=np.float32))
    return (x.reshape(len(x), SIDE * SIDE) / (PIXEL_MAX / 2) - 1.0).float()


def to_pixels(x) -> np.ndarray:
    """The inverse of :func:`to_unit`: vectors in [−1, 1] (N, 64) → images (N, 8, 8) float32 in [0, 16]."""
    x = torch.as_tensor(x).detach().float().reshape(-1, SIDE, SIDE)
    return ((x.clamp(-1, 1) + 1.0) * (PIXEL_MAX / 2)).numpy()


def split_digits(n_train: int = N_CLASSIFIER_TRAIN):
    """(train images, train labels, held-out images, held-out labels): the first ``n_train`` and the rest."""
    images, labels = digits()
    return images[:n_train], labels[:n_train], images[n_train:], labels[n_train:]


class DigitClassifier(nn.Module):
    """64 → 64 → 32 → 10 with ReLUs, float64. Inputs: pixel images (N, 8, 8) or (N, 64) in [0, 16]."""

    def __init__(self):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(64, 64), nn.ReLU(), nn.Linear(64, 32), nn.ReLU())
        self.head = nn.Linear(32, 10)
        self.double()

    def _inputs(self, images) -> torch.Tensor:
        x = torch.as_tensor(np.asarray(images, dtype=np.float64)).reshape(-1, SIDE * SIDE)
        return x / PIXEL_MAX

    def forward(self, images) -> torch.Tensor:
        return self.head(self.body(self._inputs(images)))

    @torch.no_grad()
    def features(self, images) -> np.ndarray:
        """(N, 32) float64: the penultimate layer, the feature space of the Fréchet distance."""
        return self.body(self._inputs(images)).numpy()

    @torch.no_grad()
    def predict(self, images) -> np.ndarray:
        """(N,) int64: the predicted digit of each image."""
        return self.forward(images).argmax(dim=1).numpy()


WEIGHTS = Path(__file__).with_name("trusted_classifier.npz")  # train_classifier()'s weights, shipped (see below)


@functools.lru_cache(maxsize=1)
def trusted_classifier() -> DigitClassifier:
    """The lesson's classifier (cached): :func:`train_classifier`'s weights, read from :data:`WEIGHTS`, which
    ships with labkit so that no kernel pays its two seconds of training (every graded notebook of lesson 05
    builds it); trained here where the file is missing. ``tests/test_gan.py`` retrains it and compares.
    Accuracy on the 297 held-out digits: 0.93."""
    if not WEIGHTS.exists():
        return train_classifier()
    clf = DigitClassifier()
    with np.load(WEIGHTS) as saved:
        clf.load_state_dict({k: torch.from_numpy(saved[k]) for k in saved.files})
    return _frozen(clf)


def train_classifier(epochs: int = 200) -> DigitClassifier:
    """Train the classifier (deterministic: float64, one thread, full-batch Adam from a fixed seed, no global
    random state touched). ``write_weights()`` stores its weights as :data:`WEIGHTS`."""
    x, y, _, _ = split_digits()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(1234)
            clf = DigitClassifier()
        opt = torch.optim.Adam(clf.parameters(), lr=1e-2, weight_decay=1e-4)
        xt, yt = torch.as_tensor(x, dtype=torch.float64), torch.as_tensor(y)
        for _ in range(epochs):
            opt.zero_grad()
            nn.functional.cross_entropy(clf(xt), yt).backward()
            opt.step()
    finally:
        torch.set_num_threads(threads)
    return _frozen(clf)


def _frozen(clf: DigitClassifier) -> DigitClassifier:
    clf.eval()
    for p in clf.parameters():
        p.requires_grad_(False)
    return clf


def write_weights(path: Path = WEIGHTS) -> None:
    """``python -c "from labkit.gan.core import write_weights; write_weights()"``: after a change of the
    classifier or its training."""
    np.savez_compressed(path, **{k: v.numpy() for k, v in train_classifier().state_dict().items()})
