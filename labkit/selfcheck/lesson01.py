"""Public checks of lesson 01 (L2 regularization): fast, fixed inputs, hints that teach.

They run in the student's kernel and prove nothing; the hidden checks at grading use other inputs.
Checks of one exercise may use the student's *own* earlier functions (e.g. the gradient is checked
against autograd of the student's penalty), so a wrong q1 shows up first where it belongs.
"""
from labkit.selfcheck import expect, public_check


def _tensor_like(got, what: str):
    import torch

    expect(isinstance(got, torch.Tensor), f"{what} must return a torch.Tensor (got {type(got).__name__}); "
                                          "stay in torch so autograd can differentiate it.")
    return got


@public_check("q1_l2_penalty")
def penalty_of_ones(ns):
    """J_L2 of one model whose weights are all ones"""
    import torch

    got = _tensor_like(ns["l2_penalty"]([torch.ones(1, 2, 2), torch.ones(1, 3, 1)], lam=1.0, m=7), "l2_penalty")
    expect(tuple(got.shape) == (1,), f"return one penalty per model: shape (K,) = (1,), got {tuple(got.shape)}. "
                                     "Sum over every dimension except the first (the model index).")
    expect(abs(float(got[0]) - 0.5) < 1e-6, "7 weights equal to 1 with λ = 1 and m = 7: the sum of squares is 7; "
                                            "multiply it by λ/(2m), not λ/m or λ.")


@public_check("q1_l2_penalty")
def penalty_per_model(ns):
    """each model gets its own λ and its own sum of squares"""
    import torch

    w = torch.stack([torch.full((2, 3), 1.0), torch.full((2, 3), 2.0)])  # model 0: ones, model 1: twos
    got = _tensor_like(ns["l2_penalty"]([w], lam=torch.tensor([0.0, 3.0]), m=6), "l2_penalty")
    expect(tuple(got.shape) == (2,), f"shape (K,) = (2,) expected, got {tuple(got.shape)}")
    expect(abs(float(got[0])) < 1e-7, "model 0 has λ = 0, so its penalty must be 0: use lam[k] for model k.")
    expect(abs(float(got[1]) - 6.0) < 1e-5, "model 1 (6 weights equal to 2, λ = 3, m = 6) is wrong: "
                                            "square each weight, sum per model, times λ_k/(2m).")


@public_check("q1_l2_penalty")
def penalty_is_differentiable(ns):
    """autograd can differentiate the penalty (needed to train with it)"""
    import torch

    w = torch.randn(2, 4, 3, generator=torch.Generator().manual_seed(0), requires_grad=True)
    got = ns["l2_penalty"]([w], lam=0.5, m=10)
    expect(isinstance(got, torch.Tensor) and got.requires_grad,
           "the result lost its gradient: avoid .item(), .detach(), numpy or float() inside l2_penalty.")


@public_check("q2_l2_penalty_grad")
def gradient_matches_autograd(ns):
    """your gradient equals autograd's gradient of your J_L2"""
    import torch

    gen = torch.Generator().manual_seed(1)
    params = [torch.randn(3, 2, 5, generator=gen, requires_grad=True), torch.randn(3, 5, 1, generator=gen,
                                                                               requires_grad=True)]
    lam, m = torch.tensor([0.0, 0.3, 2.0]), 11
    auto = torch.autograd.grad(ns["l2_penalty"](params, lam, m).sum(), params)
    got = ns["l2_penalty_grad"]([p.detach() for p in params], lam, m)
    expect(isinstance(got, (list, tuple)) and len(got) == 2, "return a list with one gradient per tensor of params")
    for g, a in zip(got, auto):
        g = _tensor_like(g, "each gradient")
        expect(tuple(g.shape) == tuple(a.shape), f"gradient shape {tuple(g.shape)} should match its parameter's "
                                                 f"{tuple(a.shape)}; reshape λ to broadcast over a model's block")
        expect(torch.allclose(g, a, rtol=1e-5, atol=1e-7),
               "differs from autograd: differentiate λ/(2m)·θ² by hand — where does the 2 go? "
               "(if q1 fails, fix q1 first: this check differentiates your penalty)")


@public_check("q3_decay_step")
def decay_without_data_gradient(ns):
    """with zero data gradient, one step only shrinks the weights"""
    import torch

    out = ns["decay_step"]([torch.ones(1, 2, 2)], [torch.zeros(1, 2, 2)], lr=0.1, lam=1.0, m=2)
    expect(isinstance(out, (list, tuple)) and len(out) == 1, "return a list with one new tensor per parameter")
    got = _tensor_like(out[0], "each new parameter")
    expect(torch.allclose(got, torch.full((1, 2, 2), 0.95)),
           "θ = 1, α = 0.1, λ = 1, m = 2: the decay factor multiplies θ; check it is 1 − αλ/m (the seed "
           "report's λ/2m is the slip this lesson corrects).")


@public_check("q3_decay_step")
def step_equals_descending_penalised_loss(ns):
    """your step equals θ − α·∇(J_data + J_L2) computed by autograd"""
    import torch

    gen = torch.Generator().manual_seed(2)
    params = [torch.randn(2, 3, 4, generator=gen, requires_grad=True)]
    x = torch.randn(4, generator=gen)
    data_loss = lambda p: (p[0] @ x).sin().mean(dim=1)  # noqa: E731  any smooth per-model loss
    lam, m, lr = torch.tensor([0.5, 4.0]), 9, 0.05
    g_data = torch.autograd.grad(data_loss(params).sum(), params)
    g_total = torch.autograd.grad((data_loss(params) + ns["l2_penalty"](params, lam, m)).sum(), params)
    got = ns["decay_step"]([p.detach() for p in params], list(g_data), lr, lam, m)
    want = params[0].detach() - lr * g_total[0]
    expect(torch.allclose(_tensor_like(got[0], "each new parameter"), want, rtol=1e-5, atol=1e-6),
           "decay θ by its factor, THEN subtract α times the data gradient (not the decayed one); use each "
           "model's own λ (if q1 fails, fix q1 first)")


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
    expect(costs.shape == (5, 4), f"costs should have shape (epochs, K) = (5, 4), got {costs.shape}: one row per "
                                  "epoch, the mean of that epoch's mini-batch costs per model")
    expect(np.isfinite(costs).all(), "costs contain NaN or inf")
    expect(not bool((model.W1.detach() == before).all()), "the weights did not change: call opt.step() "
                                                        "after backward() on every mini-batch")


@public_check("q4_train")
def train_applies_the_penalty(ns):
    """a large λ ends with smaller weights than λ = 0 (same data, same start)"""
    import torch

    cfg, stack, model = _tiny_problem(ns, epochs=40)
    costs = ns["train"](model, stack, cfg, progress=False)
    norms = torch.sqrt(sum(w.detach().pow(2).flatten(1).sum(1) for w in model.weights))
    expect(bool(norms[1] < norms[0]) and bool(norms[3] < norms[2]),
           "the λ = 20 models should end with a smaller weight norm than the λ = 0 ones: add "
           "l2_penalty(model.penalised(cfg.include_biases), stack.lam, m) to each model's mini-batch cost")
    expect(float(costs[0][1]) > float(costs[0][0]), "the recorded cost of a λ > 0 model should include its "
                                                    "penalty (record the penalised cost)")


@public_check("q4_train")
def train_is_reproducible(ns):
    """two runs with the same config give the same result (seeded shuffling)"""
    import numpy as np

    runs = []
    for _ in range(2):
        cfg, stack, model = _tiny_problem(ns, epochs=3)
        runs.append(np.asarray(ns["train"](model, stack, cfg, progress=False)))
    a, b = runs
    expect(np.allclose(a, b), "make the mini-batch order come from torch.Generator().manual_seed(cfg.shuffle_seed), "
                              "created once per call of train")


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
    expect(((acc >= 0) & (acc <= 1)).all() and (acc > 0.3).all(), "accuracies are fractions of the held-out grid "
                                                                   "classified correctly, in [0, 1]")
    expect((norm[:, 2] < norm[:, 0]).all(), "the λ = 40 models should have smaller weights than λ = 0: measure "
                                            "the norm of the trained weight matrices (not the biases)")
