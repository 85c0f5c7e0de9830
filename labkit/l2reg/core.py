"""Lesson 01 (L2 regularization): the provided code — data, the stacked model, mini-batches, plots.

After the ITA CT-213 Keras lab (``test_keras.py``): 200 points uniform in [-10, 10]², labelled by
``gtz`` (x0 + x1 > 0) or ``xor`` (the two coordinates have different signs) *before* uniform input
noise of ±2 is added, so points near the true boundary can sit on the wrong side of it. A 2-50-1
sigmoid network trained 5 000 epochs will happily memorise those points; the L2 penalty is what the
student writes to stop it. Nothing here computes the penalty, its gradient, a training step or an
accuracy — those are the graded exercises of the lesson notebook.

Speed: six small networks trained one after the other spend their time in Python and autograd
overhead, not arithmetic. :class:`StackedMLP` keeps K independent networks in tensors with a
leading model dimension and runs them with one ``torch.baddbmm`` per layer, so one forward, one
backward and one (fused) Adam step train all K at once. Because the summed loss of independent
models has block-separate gradients and Adam is element-wise, this is *exactly* K independent
trainings (``tests/test_l2reg.py`` checks it against ``nn.Sequential`` copies).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator, NamedTuple, Sequence

import numpy as np
import torch
from torch import nn

LABELLINGS = ("gtz", "xor")


@dataclass
class L2Config:
    """Hyperparameters of the lesson's experiment (defaults = the lab's, full budget)."""

    n_train: int = 200  # training points per dataset (the lab's num_cases)
    box: float = 10.0  # inputs are uniform in [-box, box]²
    noise: float = 2.0  # input noise, uniform in [-noise, noise]², added AFTER labelling
    hidden: int = 50  # sigmoid units of the hidden layer (the lab's Dense(50))
    epochs: int = 5000  # passes over the training set (the lab's num_epochs)
    batch_size: int = 50  # mini-batch size (Keras' fit(batch_size=...); 4 steps per epoch)
    lr: float = 1e-3  # Adam's learning rate (Keras' and torch's default)
    # λ compared, in this lesson's convention J_L2 = λ/(2m)·Σθ²: the lab's Keras l2(0.002) and its
    # report's l2(0.02) are λ = 2m·0.002 = 0.8 and 2m·0.02 = 8 with m = 200
    lams: tuple[float, ...] = (0.0, 0.8, 8.0)
    include_biases: bool = False  # penalise biases too? (Keras' kernel_regularizer does not)
    data_seed: int = 0  # seeds the two datasets (gtz uses data_seed, xor data_seed + 1)
    init_seed: int = 0  # seeds the initial weights (shared by all λ of one dataset)
    shuffle_seed: int = 0  # seeds the mini-batch order (shared by all models)
    grid_side: int = 100  # the held-out grid has grid_side² clean points


def label(kind: str, x: np.ndarray | torch.Tensor) -> np.ndarray:
    """The true labels (0./1., float32) of points ``x`` of shape (n, 2) for labelling ``kind``.

    ``gtz``: 1 where x0 + x1 > 0. ``xor``: 1 where x0 and x1 have different signs (quadrants II, IV).
    """
    x = np.asarray(x, dtype=np.float64)
    if kind == "gtz":
        y = x[:, 0] + x[:, 1] > 0
    elif kind == "xor":
        y = (x[:, 0] > 0) != (x[:, 1] > 0)
    else:
        raise ValueError(f"unknown labelling {kind!r}; use one of {LABELLINGS}")
    return y.astype(np.float32)


class Dataset(NamedTuple):
    """A training set: noisy inputs ``x`` (n, 2), labels ``y`` (n,) of the clean inputs ``x_clean``."""

    kind: str
    x: torch.Tensor
    y: torch.Tensor
    x_clean: torch.Tensor

    @property
    def n_flipped(self) -> int:
        """How many noisy points lie on the wrong side of the true boundary (noise the net can memorise)."""
        return int((label(self.kind, self.x.numpy()) != self.y.numpy()).sum())


def make_dataset(kind: str, n: int = 200, box: float = 10.0, noise: float = 2.0, seed: int = 0) -> Dataset:
    """The lab's data: ``n`` points uniform in [-box, box]², labelled, THEN shifted by uniform noise."""
    rng = np.random.default_rng(seed)
    x_clean = rng.uniform(-box, box, size=(n, 2))
    y = label(kind, x_clean)  # labels of the clean points: the noise below corrupts the inputs only
    x = x_clean + rng.uniform(-noise, noise, size=(n, 2))

    def as_t(a):
        return torch.as_tensor(a, dtype=torch.float32)

    return Dataset(kind, as_t(x), as_t(y), as_t(x_clean))


def make_datasets(cfg: L2Config) -> dict[str, Dataset]:
    """Both labellings of the lesson, each from its own seed (``cfg.data_seed`` + index)."""
    return {
        kind: make_dataset(kind, cfg.n_train, cfg.box, cfg.noise, seed=cfg.data_seed + i)
        for i, kind in enumerate(LABELLINGS)
    }


class Grid(NamedTuple):
    """The clean held-out set: the ``side``² centres of a regular grid over [-box, box]²."""

    x: torch.Tensor  # (side², 2), row-major: x[i * side + j] = (xs[j], xs[i])
    xs: np.ndarray  # (side,) the coordinates along each axis (for contourf)
    side: int


def heldout_grid(side: int = 100, box: float = 10.0) -> Grid:
    """Cell centres never lie on an axis, so every ``xor`` label is unambiguous; the ``side`` centres on
    the diagonal x0 + x1 = 0 are labelled 0 by the ``gtz`` rule (1% of an even grid, equal for all λ)."""
    xs = (np.arange(side) + 0.5) / side * 2 * box - box
    g0, g1 = np.meshgrid(xs, xs)
    pts = np.stack([g0.ravel(), g1.ravel()], axis=1)
    return Grid(torch.as_tensor(pts, dtype=torch.float32), xs, side)


def _glorot_uniform(fan_in: int, fan_out: int, shape: tuple[int, ...], gen: torch.Generator) -> torch.Tensor:
    limit = math.sqrt(6.0 / (fan_in + fan_out))  # Keras' default kernel initialiser
    return (torch.rand(shape, generator=gen, dtype=torch.float32) * 2 - 1) * limit


class StackedMLP(nn.Module):
    """K independent Linear(2→H)+sigmoid → Linear(H→1) networks, stored with a leading model dimension.

    Parameters: ``W1`` (K, 2, H), ``b1`` (K, 1, H), ``W2`` (K, H, 1), ``b2`` (K, 1, 1). Model k is
    initialised like Keras' ``Dense`` (Glorot-uniform weights, zero biases) from ``seeds[k]``, so two
    models with the same seed start identical — the lesson gives every λ of one dataset the same start.
    ``forward`` returns *logits*: the output sigmoid is folded into
    ``binary_cross_entropy_with_logits`` (same loss, numerically stable); ``predict_proba`` applies it.
    """

    def __init__(self, seeds: Sequence[int], hidden: int = 50):
        super().__init__()
        first, second = [], []
        for seed in seeds:
            gen = torch.Generator().manual_seed(int(seed))
            first.append(_glorot_uniform(2, hidden, (2, hidden), gen))
            second.append(_glorot_uniform(hidden, 1, (hidden, 1), gen))
        k = len(first)
        self.W1 = nn.Parameter(torch.stack(first))
        self.b1 = nn.Parameter(torch.zeros(k, 1, hidden))
        self.W2 = nn.Parameter(torch.stack(second))
        self.b2 = nn.Parameter(torch.zeros(k, 1, 1))

    @property
    def n_models(self) -> int:
        return self.W1.shape[0]

    @property
    def weights(self) -> list[nn.Parameter]:
        """The weight matrices [W1, W2] (what Keras' ``kernel_regularizer`` penalises)."""
        return [self.W1, self.W2]

    @property
    def biases(self) -> list[nn.Parameter]:
        return [self.b1, self.b2]

    def penalised(self, include_biases: bool = False) -> list[nn.Parameter]:
        """The parameters the L2 penalty applies to: the weights, plus the biases if asked."""
        return self.weights + (self.biases if include_biases else [])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (K, B) for inputs ``x`` of shape (K, B, 2) — or (B, 2), then shared by all models."""
        if x.dim() == 2:
            x = x.expand(self.n_models, -1, -1)
        h = torch.sigmoid(torch.baddbmm(self.b1, x, self.W1))
        return torch.baddbmm(self.b2, h, self.W2).squeeze(-1)

    @torch.no_grad()
    def predict_proba(self, x: torch.Tensor) -> torch.Tensor:
        """P(y = 1 | x) of every model, shape (K, B)."""
        return torch.sigmoid(self(x))

    def to_sequential(self, k: int) -> nn.Sequential:
        """A detached ``nn.Sequential`` copy of model k (Linear, Sigmoid, Linear; it outputs logits)."""
        hidden = self.W1.shape[2]
        net = nn.Sequential(nn.Linear(2, hidden), nn.Sigmoid(), nn.Linear(hidden, 1))
        with torch.no_grad():
            net[0].weight.copy_(self.W1[k].T)
            net[0].bias.copy_(self.b1[k, 0])
            net[2].weight.copy_(self.W2[k].T)
            net[2].bias.copy_(self.b2[k, 0])
        return net


class Stack(NamedTuple):
    """Training sets and λ of K models laid out for a :class:`StackedMLP`: model k = (kinds[k], lams[k])."""

    x: torch.Tensor  # (K, n, 2)
    y: torch.Tensor  # (K, n)
    lam: torch.Tensor  # (K,)
    kinds: list[str]
    lams: list[float]


def stack_models(datasets: dict[str, Dataset], lams: Sequence[float]) -> Stack:
    """One model per (dataset, λ), datasets outermost: k = dataset_index * len(lams) + lam_index."""
    kinds = [kind for kind in datasets for _ in lams]
    lam_list = [float(lam) for _ in datasets for lam in lams]
    x = torch.stack([datasets[kind].x for kind in kinds])
    y = torch.stack([datasets[kind].y for kind in kinds])
    return Stack(x, y, torch.tensor(lam_list, dtype=torch.float32), kinds, lam_list)


def minibatches(
    x: torch.Tensor, y: torch.Tensor, batch_size: int, generator: torch.Generator
) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
    """One epoch of shuffled mini-batches ``(xb (K, B, 2), yb (K, B))``; the last one may be smaller.

    One permutation per epoch, shared by all K models (like Keras' ``fit(shuffle=True)``), so models
    that differ only in λ also see the same batches in the same order.
    """
    order = torch.randperm(x.shape[1], generator=generator)
    xs, ys = x[:, order], y[:, order]  # one gather per epoch; the batches below are views
    for start in range(0, x.shape[1], batch_size):
        yield xs[:, start : start + batch_size], ys[:, start : start + batch_size]


class PerModelAdamW:
    """``torch.optim.AdamW`` for a :class:`StackedMLP`, with one ``weight_decay`` per model.

    AdamW's own ``weight_decay`` is one number per parameter group, and the K stacked models share each
    tensor, so it cannot give them different decays. AdamW's decay is *decoupled* from the gradient:
    each step multiplies the weights by (1 − lr·wd) and then takes Adam's step, which does not depend on
    the weights' values — so Adam followed by that multiplication, per model, is the same arithmetic
    (``tests/test_l2reg.py`` checks it against ``torch.optim.AdamW``). Decays the weights W1, W2 only;
    the biases get Adam's step alone. Use it wherever an optimizer is expected (``zero_grad``, ``step``).
    """

    def __init__(self, model: StackedMLP, lr: float, weight_decay: Sequence[float] | torch.Tensor):
        self.adam = torch.optim.Adam(model.parameters(), lr=lr, fused=True)
        self.weights = model.weights
        factor = 1 - lr * torch.as_tensor(weight_decay, dtype=torch.float32)
        self.factor = factor.expand(model.n_models).reshape(-1, 1, 1)

    def zero_grad(self, set_to_none: bool = True) -> None:
        self.adam.zero_grad(set_to_none=set_to_none)

    @torch.no_grad()
    def step(self) -> None:
        for w in self.weights:
            w.mul_(self.factor)  # θ ← (1 − lr·wd_k)·θ, as torch's AdamW does before its Adam update
        self.adam.step()
