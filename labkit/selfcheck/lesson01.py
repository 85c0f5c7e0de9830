"""Public checks of lesson 01 (L2 regularization): fast, fixed inputs, hints that teach.

They run in the student's kernel and prove nothing; the hidden checks at grading use other inputs.
Checks of one exercise may use the student's *own* earlier functions (e.g. the gradient is checked
against autograd of the student's penalty), so a wrong q1 shows up first where it belongs.
"""

from labkit.selfcheck import expect, public_check


def _tensor_like(got, what: str):
    import torch

    expect(
        isinstance(got, torch.Tensor),
        f"{what} must return a torch.Tensor (got {type(got).__name__}); "
        "stay in torch so autograd can differentiate it.",
    )
    return got


@public_check("q1_l2_penalty")
def penalty_of_ones(ns):
    """J_L2 of one model whose weights are all ones"""
    import torch

    got = _tensor_like(ns["l2_penalty"]([torch.ones(1, 2, 2), torch.ones(1, 3, 1)], lam=1.0, m=7), "l2_penalty")
    expect(
        tuple(got.shape) == (1,),
        f"return one penalty per model: shape (K,) = (1,), got {tuple(got.shape)}. "
        "Sum over every dimension except the first (the model index).",
    )
    expect(
        abs(float(got[0]) - 0.5) < 1e-6,
        "7 weights equal to 1 with λ = 1 and m = 7: the sum of squares is 7; multiply it by λ/(2m), not λ/m or λ.",
    )


@public_check("q1_l2_penalty")
def penalty_per_model(ns):
    """each model gets its own λ and its own sum of squares"""
    import torch

    w = torch.stack([torch.full((2, 3), 1.0), torch.full((2, 3), 2.0)])  # model 0: ones, model 1: twos
    got = _tensor_like(ns["l2_penalty"]([w], lam=torch.tensor([0.0, 3.0]), m=6), "l2_penalty")
    expect(tuple(got.shape) == (2,), f"shape (K,) = (2,) expected, got {tuple(got.shape)}")
    expect(abs(float(got[0])) < 1e-7, "model 0 has λ = 0, so its penalty must be 0: use lam[k] for model k.")
    expect(
        abs(float(got[1]) - 6.0) < 1e-5,
        "model 1 (6 weights equal to 2, λ = 3, m = 6) is wrong: square each weight, sum per model, times λ_k/(2m).",
    )


@public_check("q1_l2_penalty")
def penalty_of_any_shape(ns):
    """tensors of any number of dimensions: a bias (K, n) and a 4-D block"""
    import torch

    got = _tensor_like(ns["l2_penalty"]([torch.ones(1, 3), torch.ones(1, 2, 2, 2)], lam=1.0, m=11), "l2_penalty")
    expect(
        tuple(got.shape) == (1,) and abs(float(got[0]) - 0.5) < 1e-6,
        "a (1, 3) tensor and a (1, 2, 2, 2) tensor of ones, λ = 1, m = 11: 11 squares of 1, so J_L2 = 0.5. "
        "Sum over every dimension but the first, however many there are.",
    )


@public_check("q1_l2_penalty")
def penalty_is_differentiable(ns):
    """autograd can differentiate the penalty (needed to train with it)"""
    import torch

    w = torch.randn(2, 4, 3, generator=torch.Generator().manual_seed(0), requires_grad=True)
    got = ns["l2_penalty"]([w], lam=0.5, m=10)
    expect(
        isinstance(got, torch.Tensor) and got.requires_grad,
        "the result lost its gradient: avoid .item(), .detach(), numpy or float() inside l2_penalty.",
    )


@public_check("q2_l2_penalty_grad")
def gradient_matches_autograd(ns):
    """your gradient equals autograd's gradient of your J_L2"""
    import torch

    gen = torch.Generator().manual_seed(1)
    params = [
        torch.randn(3, 2, 5, generator=gen, requires_grad=True),
        torch.randn(3, 5, 1, generator=gen, requires_grad=True),
    ]
    lam, m = torch.tensor([0.0, 0.3, 2.0]), 11
    auto = torch.autograd.grad(ns["l2_penalty"](params, lam, m).sum(), params)
    got = ns["l2_penalty_grad"]([p.detach() for p in params], lam, m)
    expect(isinstance(got, (list, tuple)) and len(got) == 2, "return a list with one gradient per tensor of params")
    for g, a in zip(got, auto):
        g = _tensor_like(g, "each gradient")
        expect(
            tuple(g.shape) == tuple(a.shape),
            f"gradient shape {tuple(g.shape)} should match its parameter's "
            f"{tuple(a.shape)}; reshape λ to broadcast over a model's block",
        )
        expect(
            torch.allclose(g, a, rtol=1e-5, atol=1e-7),
            "differs from autograd: differentiate λ/(2m)·θ² by hand — where does the 2 go? "
            "(if q1 fails, fix q1 first: this check differentiates your penalty)",
        )


@public_check("q3_decay_step")
def decay_without_data_gradient(ns):
    """with zero data gradient, one step only shrinks the weights"""
    import torch

    out = ns["decay_step"]([torch.ones(1, 2, 2)], [torch.zeros(1, 2, 2)], lr=0.1, lam=1.0, m=2)
    expect(isinstance(out, (list, tuple)) and len(out) == 1, "return a list with one new tensor per parameter")
    got = _tensor_like(out[0], "each new parameter")
    expect(
        torch.allclose(got, torch.full((1, 2, 2), 0.95)),
        "θ = 1, α = 0.1, λ = 1, m = 2: the decay factor multiplies θ; check it is 1 − αλ/m (the seed "
        "report's λ/2m is the slip this lesson corrects).",
    )


@public_check("q3_decay_step")
def step_equals_descending_penalised_loss(ns):
    """your step equals θ − α·∇(J_data + J_L2) computed by autograd"""
    import torch

    gen = torch.Generator().manual_seed(2)
    params = [torch.randn(2, 3, 4, generator=gen, requires_grad=True)]
    x = torch.randn(4, generator=gen)

    def data_loss(p):  # any smooth per-model loss
        return (p[0] @ x).sin().mean(dim=1)

    lam, m, lr = torch.tensor([0.5, 4.0]), 9, 0.05
    g_data = torch.autograd.grad(data_loss(params).sum(), params)
    g_total = torch.autograd.grad((data_loss(params) + ns["l2_penalty"](params, lam, m)).sum(), params)
    got = ns["decay_step"]([p.detach() for p in params], list(g_data), lr, lam, m)
    want = params[0].detach() - lr * g_total[0]
    expect(
        torch.allclose(_tensor_like(got[0], "each new parameter"), want, rtol=1e-5, atol=1e-6),
        "decay θ by its factor, THEN subtract α times the data gradient (not the decayed one); use each "
        "model's own λ (if q1 fails, fix q1 first)",
    )


@public_check("q3_decay_step")
def decay_leaves_inputs_alone(ns):
    """the step returns new tensors and leaves params and data_grads unchanged"""
    import torch

    params, grads = [torch.full((2, 2, 3), 2.0)], [torch.full((2, 2, 3), 0.5)]
    ns["decay_step"](params, grads, lr=0.1, lam=torch.tensor([1.0, 3.0]), m=4)
    expect(
        bool((params[0] == 2.0).all()) and bool((grads[0] == 0.5).all()),
        "your decay_step changed its inputs: build each new tensor from p and g (no `p -= ...`, `p.mul_`, "
        "`p.sub_`); the caller still needs the old θ",
    )


def _tiny_problem(ns, epochs=30, lams=(0.0, 20.0), include_biases=False):
    from labkit import l2reg

    cfg = l2reg.L2Config(n_train=40, hidden=6, epochs=epochs, lams=lams, include_biases=include_biases, lr=0.01)
    datasets = l2reg.make_datasets(cfg)
    stack = l2reg.stack_models(datasets, cfg.lams)
    model = l2reg.StackedMLP(seeds=[0] * len(stack.kinds), hidden=cfg.hidden)
    return cfg, stack, model


@public_check("q4_train")
def train_returns_per_epoch_costs(ns):
    """train(...) updates every model and returns costs of shape (epochs, K)"""
    import numpy as np

    cfg, stack, model = _tiny_problem(ns, epochs=5)
    before = model.W1.detach().clone()
    costs = ns["train"](model, stack, cfg, progress=False)
    costs = np.asarray(costs)
    expect(
        costs.shape == (5, 4),
        f"costs should have shape (epochs, K) = (5, 4), got {costs.shape}: one row per "
        "epoch, the mean of that epoch's mini-batch costs per model",
    )
    expect(np.isfinite(costs).all(), "costs contain NaN or inf")
    expect(
        not bool((model.W1.detach() == before).all()),
        "the weights did not change: call opt.step() after backward() on every mini-batch",
    )


@public_check("q4_train")
def train_applies_the_penalty(ns):
    """a large λ ends with smaller weights than λ = 0 (same data, same start)"""
    import torch

    cfg, stack, model = _tiny_problem(ns, epochs=40)
    costs = ns["train"](model, stack, cfg, progress=False)
    norms = torch.sqrt(sum(w.detach().pow(2).flatten(1).sum(1) for w in model.weights))
    expect(
        bool(norms[1] < norms[0]) and bool(norms[3] < norms[2]),
        "the λ = 20 models should end with a smaller weight norm than the λ = 0 ones: add "
        "l2_penalty(model.penalised(cfg.include_biases), stack.lam, m) to each model's mini-batch cost",
    )
    expect(
        float(costs[0][1]) > float(costs[0][0]),
        "the recorded cost of a λ > 0 model should include its penalty (record the penalised cost)",
    )


@public_check("q4_train")
def train_is_reproducible(ns):
    """two runs with the same config give the same result (seeded shuffling)"""
    import numpy as np

    runs = []
    for _ in range(2):
        cfg, stack, model = _tiny_problem(ns, epochs=3)
        runs.append(np.asarray(ns["train"](model, stack, cfg, progress=False)))
    a, b = runs
    expect(
        np.allclose(a, b),
        "make the mini-batch order come from torch.Generator().manual_seed(cfg.shuffle_seed), "
        "created once per call of train",
    )


@public_check("q5_run_experiment")
def experiment_reports_every_model(ns):
    """run_experiment returns accuracies and weight norms, one per (dataset, λ)"""
    import numpy as np

    from labkit import l2reg

    cfg = l2reg.L2Config(n_train=40, hidden=6, epochs=20, lams=(0.0, 2.0, 40.0), grid_side=30, lr=0.01)
    out = ns["run_experiment"](cfg, progress=False)
    expect(isinstance(out, dict), "return a dict (see the exercise card for its keys)")
    for key in ("heldout_accuracy", "weight_norm"):
        expect(key in out, f"the result has no {key!r}")
        v = np.asarray(out[key], dtype=float)
        expect(v.shape == (2, 3), f"{key} should have shape (n_datasets, n_lams) = (2, 3), got {v.shape}")
    acc, norm = np.asarray(out["heldout_accuracy"], float), np.asarray(out["weight_norm"], float)
    expect(
        ((acc >= 0) & (acc <= 1)).all() and (acc > 0.3).all(),
        "accuracies are fractions of the held-out grid classified correctly, in [0, 1]",
    )
    expect(
        (norm[:, 2] < norm[:, 0]).all(),
        "the λ = 40 models should have smaller weights than λ = 0: measure "
        "the norm of the trained weight matrices (not the biases)",
    )


class _SpyOptimizer:
    """An optimizer wrapper that counts zero_grad() and step() calls (steps on un-zeroed gradients too)."""

    def __init__(self, opt):
        self.opt, self.steps, self.zero_grads, self.unzeroed, self._zeroed = opt, 0, 0, 0, True

    def zero_grad(self, set_to_none=True):
        self.zero_grads, self._zeroed = self.zero_grads + 1, True
        self.opt.zero_grad(set_to_none=set_to_none)

    def step(self, closure=None):
        self.unzeroed += not self._zeroed
        self.steps, self._zeroed = self.steps + 1, False
        return self.opt.step()

    def __getattr__(self, name):
        return getattr(self.__dict__["opt"], name)


def _watching(ns, names, wrap):
    """Temporarily replace ``ns[name]`` by ``wrap(name, original)`` for each name; returns a restore()."""
    saved = {n: ns.get(n) for n in names}
    for n in names:
        if callable(saved[n]):
            ns[n] = wrap(n, saved[n])
    return lambda: ns.update(saved)


@public_check("q4_train")
def train_follows_the_steps(ns):
    """train uses the optimizer given, zeroes gradients, penalises with m = all training examples"""
    import dataclasses

    import torch

    cfg, stack, model = _tiny_problem(ns, epochs=3)
    cfg = dataclasses.replace(cfg, batch_size=16)  # 3 mini-batches per epoch, none of them m examples
    spy = _SpyOptimizer(torch.optim.SGD(model.parameters(), lr=0.1))
    seen = {"m": set(), "tensors": set(), "generators": set()}

    def wrap(name, fn):
        def penalty(params, lam, m):
            seen["m"].add(m)
            seen["tensors"].add(tuple(id(p) for p in params))
            return fn(params, lam, m)

        def batches(x, y, batch_size, generator, *a, **k):
            seen["generators"].add(id(generator))
            return fn(x, y, batch_size, generator, *a, **k)

        return penalty if name == "l2_penalty" else batches

    restore = _watching(ns, ("l2_penalty", "minibatches"), wrap)
    try:
        ns["train"](model, stack, cfg, progress=False, optimizer=spy)
    finally:
        restore()
    per_epoch = -(-stack.x.shape[1] // cfg.batch_size)
    expect(
        spy.steps == cfg.epochs * per_epoch,
        f"3 epochs of {per_epoch} mini-batches each should take "
        f"{3 * per_epoch} steps of the optimizer passed in; yours took {spy.steps} (use `optimizer` when given)",
    )
    expect(
        spy.unzeroed == 0,
        f"{spy.unzeroed} of your steps used gradients left over from earlier mini-batches: "
        "zero the gradients before each backward",
    )
    expect(
        seen["m"] <= {stack.x.shape[1]},
        f"l2_penalty got m = {sorted(seen['m'])}; m is the number of training "
        f"examples ({stack.x.shape[1]}), not the size of a mini-batch",
    )
    want = tuple(id(p) for p in model.penalised(cfg.include_biases))
    expect(
        seen["tensors"] <= {want},
        "penalise exactly model.penalised(cfg.include_biases): the weights only unless cfg.include_biases",
    )
    expect(
        len(seen["generators"]) <= 1,
        "every epoch should shuffle with the same generator, created once "
        "before the epochs (a new one per epoch repeats the same order)",
    )


@public_check("q4_train")
def backward_of_the_summed_cost(ns):
    """one SGD step (lr = 1, one mini-batch) moves every model by the gradient of its own cost"""
    import copy
    import dataclasses

    import torch
    import torch.nn.functional as F

    cfg, stack, model = _tiny_problem(ns, epochs=1)
    cfg, m = dataclasses.replace(cfg, batch_size=stack.x.shape[1]), stack.x.shape[1]  # one batch: all m points
    start = copy.deepcopy(model)
    ns["train"](model, stack, cfg, progress=False, optimizer=torch.optim.SGD(model.parameters(), lr=1.0))
    bce = F.binary_cross_entropy_with_logits(start(stack.x), stack.y, reduction="none").mean(1)
    pen = stack.lam / (2 * m) * sum(w.pow(2).flatten(1).sum(1) for w in start.penalised(cfg.include_biases))
    grads = torch.autograd.grad((bce + pen).sum(), list(start.parameters()))
    moved = [(a - b).detach() for a, b in zip(start.parameters(), model.parameters())]
    ratio = sum(float((d * g).sum()) for d, g in zip(moved, grads)) / sum(float(g.pow(2).sum()) for g in grads)
    expect(
        abs(ratio - 1) < 1e-3,
        f"one SGD step with lr = 1 moved the {len(stack.kinds)} models by {ratio:.4g} "
        "times the gradient of the summed cost; expected 1 — backward the SUM of the K costs (their mean "
        f"divides every model's gradient by K = {len(stack.kinds)}; Adam hides this factor, SGD shows it)",
    )


@public_check("q4_train")
def cost_is_data_plus_penalty(ns):
    """with a learning rate of 0, the recorded cost is the data cost plus J_L2"""
    import numpy as np
    import torch
    import torch.nn.functional as F

    from labkit import l2reg

    cfg = l2reg.L2Config(n_train=40, hidden=6, epochs=2, batch_size=20, lams=(0.0, 20.0), lr=0.01)
    stack = l2reg.stack_models(l2reg.make_datasets(cfg), cfg.lams)
    model = l2reg.StackedMLP(seeds=[0, 0, 1, 1], hidden=cfg.hidden)
    costs = np.asarray(
        ns["train"](model, stack, cfg, progress=False, optimizer=torch.optim.SGD(model.parameters(), lr=0.0)),
        dtype=float,
    )
    with torch.no_grad():  # the model never moves, and two equal batches average to the whole set
        data = F.binary_cross_entropy_with_logits(model(stack.x), stack.y, reduction="none").mean(1)
        pen = 20.0 / (2 * 40) * sum(w.pow(2).flatten(1).sum(1) for w in model.weights) * (stack.lam > 0)
    expect(costs.shape == (2, 4), f"costs should have shape (epochs, K) = (2, 4), got {costs.shape}")
    expect(
        np.allclose(costs[:, 0], data[0].item(), rtol=1e-4),
        f"model 0 (λ = 0) should record its mean mini-batch cross-entropy {data[0].item():.4f} in every "
        f"epoch; yours: {costs[:, 0].round(4).tolist()} (average over the epoch's mini-batches)",
    )
    expect(
        np.allclose(costs[:, 1], (data + pen)[1].item(), rtol=1e-4),
        f"model 1 (λ = 20) should record cross-entropy + J_L2 = {(data + pen)[1].item():.4f}; yours: "
        f"{costs[:, 1].round(4).tolist()} (record the penalised cost)",
    )


@public_check("q5_run_experiment")
def experiment_measures_its_own_model(ns):
    """the reported accuracies and norms are those of the returned model, on the data the card names"""
    import numpy as np
    import torch

    from labkit import l2reg

    cfg = l2reg.L2Config(n_train=40, hidden=6, epochs=10, lams=(0.0, 30.0), grid_side=20, lr=0.02, init_seed=3)
    starts = []

    def wrap(name, fn):
        def train(model, *a, **k):
            starts.append(model.W1.detach().clone())
            return fn(model, *a, **k)

        return train

    restore = _watching(ns, ("train",), wrap)
    try:
        out = ns["run_experiment"](cfg, progress=False)
    finally:
        restore()
    expect(
        len(starts) == 1, f"train all (dataset, λ) models in one call of train(); yours called it {len(starts)} times"
    )
    first = l2reg.StackedMLP(seeds=[3, 3, 4, 4], hidden=6).W1
    expect(
        torch.equal(starts[0], first),
        "the models did not start from the card's initial weights: one seed per "
        "DATASET (cfg.init_seed + d), shared by all its λ",
    )
    model, grid, stack = out["model"], l2reg.heldout_grid(cfg.grid_side, cfg.box), out["stack"]
    truth = torch.stack([torch.as_tensor(l2reg.label(kind, grid.x)) for kind in stack.kinds])
    with torch.no_grad():
        held = ((model(grid.x) > 0).float() == truth).float().mean(1).reshape(2, 2).numpy()
        train = ((model(stack.x) > 0).float() == stack.y).float().mean(1).reshape(2, 2).numpy()
        norm = torch.sqrt(sum(w.pow(2).flatten(1).sum(1) for w in model.weights)).reshape(2, 2).numpy()
    rows = "(row = dataset, column = λ)"
    for key, want, where in (
        (
            "heldout_accuracy",
            held,
            f"the clean held-out grid, predictions logit > 0 against label(kind, grid.x) {rows}",
        ),
        ("train_accuracy", train, f"each model's own noisy training set {rows}"),
        ("weight_norm", norm, f"its weights: sqrt(Σ W1² + Σ W2²), biases left out {rows}"),
    ):
        got = np.asarray(out.get(key), dtype=float)
        expect(
            got.shape == want.shape and np.allclose(got, want, atol=1e-5),
            f"{key} {got.round(4).tolist()} is not what your returned model gives on {where}",
        )
