"""Hidden checks of lesson 01 (L2 regularization), instructor-only. Judges redraw the probes' inputs from
``ctx.rng``; spies watch train()'s optimizer, l2_penalty and minibatches, and run_experiment's train() calls."""

import functools

from labkit.grader.authoring import (
    OptimizerSpy,
    Recorder,
    all_of,
    array,
    at,
    check,
    close,
    guard,
    judge,
    kernel,
    probe,
    same_tensors,
    value,
)

GRADING_PARAMETERS = {"EPOCHS": 30, "COMPARE_EPOCHS": 30, "GRID_SIDE": 40, "SWEEP_SEEDS": 0}
CELL_TIMEOUT = 120
NOTEBOOK_TIMEOUT = 600
PROBE_TIMEOUT = 60
TIGHT = {"rtol": 1e-5, "atol": 1e-7}
NAMES = ("W1", "b1", "W2", "b2")


@kernel
def tensor_case(rng, q):
    """q1–q3's inputs (q = 1, 2, 3): k models' stacked tensors, λ per model, m, a shared λ; q3: data grads, α."""
    import types

    import torch

    k = int(rng.integers(2, 5))
    first = ((1, 5), (1, 7))  # a tensor's other dimensions: a number, or a range
    dims = {1: [first, ((2, 7), 1), (1, (1, 5))], 2: [first, ((1, 4),)], 3: [first, ((1, 6), 1)]}[q]
    shapes = [(k, *(int(rng.integers(*d)) if isinstance(d, tuple) else d for d in s)) for s in dims]

    def draw(sd):
        return [torch.tensor(rng.normal(0, sd, s), dtype=torch.float32, requires_grad=q == 1) for s in shapes]

    c = types.SimpleNamespace(params=draw(1.5 if q == 1 else 2.0), m=None)
    if q == 3:
        c.grads = draw(1.0)
        c.lr = float(rng.uniform(0.01, 0.5))
        c.m = int(rng.integers(5, 50))
    c.lam = torch.tensor(rng.uniform(0.0, 5.0, size=k), dtype=torch.float32)
    c.m = c.m or int(rng.integers(5, 400))
    c.shared = float(rng.uniform(0.1, 3.0))
    if q == 1:  # a bias-like (K, n) and a 4-D tensor: the rule "any shape" in every draw
        odd = [(k, int(rng.integers(2, 9))), (k, *(int(v) for v in rng.integers(1, 4, size=3)))]
        c.odd = [torch.tensor(rng.normal(0, 1.5, s), dtype=torch.float32) for s in odd]
    return c


@kernel
def small_problem(rng, experiment=False):
    """L2Config fields of q4's small random training run, or of q5's experiment."""

    def draw(lo, hi=10_000):
        return int(rng.integers(lo, hi))

    fields = {
        "n_train": draw(30, 64),
        "hidden": draw(3, 9),
        "epochs": draw(5, 12) if experiment else draw(4, 9),
        "batch_size": draw(8, 24),
        "lr": 0.02 if experiment else 0.01,
        "lams": (0.0, round(float(rng.uniform(2.0, 30.0)), 3)),
    }
    if experiment:
        return {
            **fields,
            "data_seed": draw(0),
            "init_seed": draw(0),
            "shuffle_seed": draw(0),
            "grid_side": draw(15, 30),
        }
    return {**fields, "include_biases": bool(draw(0, 2)), "data_seed": draw(0), "shuffle_seed": draw(0)}


@kernel
def numbered(**lists):
    """``numbered(vec=[a, b])`` → ``{"vec0": a, "vec1": b}``: one key per tensor, each judged alone."""
    return {f"{name}{i}": t for name, ts in lists.items() for i, t in enumerate(ts)}


@kernel
def weights_of(model):
    return {n: getattr(model, n).detach().clone() for n in ("W1", "b1", "W2", "b2")}  # NAMES: constants stay here


@kernel
class LoopRecorder(Recorder):
    """train()'s calls: l2_penalty's m and tensors (by name), minibatches' generator (by position, as the card)."""

    def __init__(self, ns, model):
        names = {id(p): n for n, p in model.named_parameters()}

        def penalty(args):  # (m, or -1 when it is no number; the penalised tensors' names)
            m = args.get("m") if isinstance(args.get("m"), (int, float)) else -1
            return (m, ",".join(names.get(id(p), "?") for p in args.get("params", ())))

        def generator(args):  # minibatches' fourth argument: (its id, its seed, or -1)
            g = (list(args.values()) + [None] * 4)[3]
            return (id(g), int(g.initial_seed()) if hasattr(g, "initial_seed") else -1)

        super().__init__(ns, {"l2_penalty": penalty, "minibatches": generator})

    def summary(self):
        pen = self.calls["l2_penalty"]
        mb = self.calls["minibatches"]
        return {
            "pen_calls": len(pen),
            "pen_m": sorted({m for m, _ in pen}),
            "pen_names": sorted({n for _, n in pen}),
            "epochs_seen": len(mb),
            "shuffling": [len({g for g, _ in mb}), sorted({s for _, s in mb})],
        }


def in_model(lam=None):
    """``describe`` for an element of a stacked tensor: its model (with that model's λ), then its entry."""

    def describe(idx):
        model = f"model {idx[0]}" + (f" (λ = {lam[idx[0]]:.3g})" if lam is not None else "")
        return model + (f", entry {at(idx[1:])}" if len(idx) > 1 else "")

    return describe


def same_models(got, ref, key, what, case, names, weight, rule):
    """The four stacked tensors of every (dataset, λ) model; a failure names the model and the entry."""

    def describe(i, name, idx):
        return f"model {int(idx[0])} ({names[idx[0]]}), {name}{at(idx[1:])}"

    return same_tensors(
        got, ref, key, what, case=case, rtol=1e-3, atol=1e-4, weight=weight, rule=rule, describe=describe
    )


def per_tensor(got, ref, c, what, returned, tol, shared=2, case="", per_model_rule="per_model"):
    """q2/q3: one result per tensor, each with one λ per model, the first ``shared`` with a shared λ."""

    def tensor(i):
        return f"tensor {i} of shape {tuple(c.params[i].shape)}, {case}m = {c.m}"

    count = check(
        value(got, "n") == ref["n"],
        f"one {returned} per parameter tensor",
        f"params held {ref['n']} tensors, you returned {value(got, 'n')}: return a list of one {returned} per tensor",
        weight=0.5,
        rule="one_per_tensor",
    )
    per_model = [
        close(
            got,
            ref,
            f"vec{i}",
            f"{what}, one λ per model",
            **tol,
            case=tensor(i),
            describe=in_model(c.lam.tolist()),
            weight=2,
            rule=per_model_rule,
        )
        for i in range(len(c.params))
    ]
    one_lambda = [
        close(
            got,
            ref,
            f"scalar{i}",
            f"{what}, one λ shared by all models",
            **tol,
            describe=in_model(),
            case=f"{tensor(i)}, λ = {c.shared:.3g} for all",
            rule="shared_lambda",
        )
        for i in range(shared)
    ]
    return [count, *per_model, *one_lambda]


@probe("q1_l2_penalty")
def penalty_and_its_autograd(ns, rng):
    import torch

    c = tensor_case(rng, 1)
    f = ns["l2_penalty"]

    def detach(v):
        return v.detach() if isinstance(v, torch.Tensor) else v

    pen = f(c.params, c.lam, c.m)
    out = {"value": detach(pen)}
    try:
        out["grads"] = list(torch.autograd.grad(pen.sum(), c.params))
    except Exception as exc:  # not differentiable: report it, keep the value checks
        out["grad_error"] = type(exc).__name__
    try:  # one shape rule broken must not cost the other checks
        out["odd"] = detach(f(c.odd, c.lam, c.m))
    except Exception as exc:
        out["odd_error"] = f"{type(exc).__name__}: {exc}"
    return {**out, "shared": detach(f([p.detach() for p in c.params[:2]], c.shared, c.m))}


@judge("q1_l2_penalty")
def penalty_matches(got, ref, ctx):
    c = tensor_case(ctx.rng("q1_l2_penalty"), 1)
    k = len(c.lam)
    what = "autograd through J_L2"
    case = f"{k} models, tensors of shapes {', '.join(str(tuple(p.shape)) for p in c.params)}, m = {c.m}"
    value_per_model = close(
        got,
        ref,
        "value",
        "J_L2 (λ per model)",
        **TIGHT,
        case=case,
        describe=in_model(c.lam.tolist()),
        weight=3,
        rule="per_model",
    )
    odd_what = "J_L2 of tensors with 1 and 3 dimensions after the model one"
    odd_case = f"{k} models, tensors of shapes {', '.join(str(tuple(p.shape)) for p in c.odd)}, m = {c.m}"
    if "odd_error" in got:
        odd_shapes = check(False, odd_what, f"{odd_case}: your l2_penalty raised {got['odd_error']}", rule="any_shape")
    else:
        odd_shapes = close(
            got, ref, "odd", odd_what, **TIGHT, case=odd_case, describe=in_model(c.lam.tolist()), rule="any_shape"
        )
    value_shared = close(
        got,
        ref,
        "shared",
        "J_L2 (one λ for all models)",
        **TIGHT,
        describe=in_model(),
        case=f"{k} models, the first two tensors, λ = {c.shared:.3g} for all, m = {c.m}",
        rule="shared_lambda",
    )
    if "grad_error" in got:
        gradient = check(
            False,
            what,
            f"{case}: autograd could not differentiate your penalty ({got['grad_error']}): "
            "keep it a torch expression of params",
            weight=2,
            rule="differentiable",
        )
    else:

        def describe(i, _, idx):
            return f"w.r.t. tensor {i}, " + in_model()(idx)

        gradient = same_tensors(
            got,
            ref,
            "grads",
            what,
            case=f"{case}, gradient of the summed penalty",
            **TIGHT,
            weight=2,
            describe=describe,
            rule="differentiable",
        )
    return [value_per_model, odd_shapes, value_shared, gradient]


@probe("q2_l2_penalty_grad", uses=["q1_l2_penalty"])
def gradient_of_random_tensors(ns, rng):
    c = tensor_case(rng, 2)
    vec = ns["l2_penalty_grad"](c.params, c.lam, c.m)
    scal = ns["l2_penalty_grad"](c.params, c.shared, c.m)
    return {"n": len(vec), **numbered(vec=vec, scalar=scal)}


@judge("q2_l2_penalty_grad")
def gradient_matches(got, ref, ctx):
    return per_tensor(got, ref, tensor_case(ctx.rng("q2_l2_penalty_grad"), 2), "∂J_L2/∂θ", "gradient", TIGHT)


@probe("q3_decay_step", uses=["q2_l2_penalty_grad"])
def decay_of_random_tensors(ns, rng):
    c = tensor_case(rng, 3)
    new = ns["decay_step"](c.params, c.grads, c.lr, c.lam, c.m)
    scal = ns["decay_step"](c.params, c.grads, c.lr, c.shared, c.m)
    return {"n": len(new), **numbered(vec=new, scalar=scal, input=c.params)}


@judge("q3_decay_step")
def decay_matches(got, ref, ctx):
    c = tensor_case(ctx.rng("q3_decay_step"), 3)
    inputs = [
        close(
            got,
            ref,
            f"input{i}",
            "inputs left unchanged",
            rtol=0,
            atol=0,
            describe=in_model(c.lam.tolist()),
            case=f"params tensor {i} after your two calls",
        )
        for i in range(2)
    ]
    tol = dict(rtol=1e-5, atol=1e-6)
    return [
        *per_tensor(got, ref, c, "decayed step", "new tensor", tol, 1, f"α = {c.lr:.3g}, ", "decay"),
        all_of(
            inputs,
            "inputs left unchanged",
            rule="no_in_place",
            suffix=" — do not modify params in place (no `p -= ...` or `p.mul_`): build new tensors",
        ),
    ]


@probe("q4_train", uses=["q1_l2_penalty"])
def trains_with_adam_then_a_given_sgd(ns, rng):
    """Adam (the default) on a small random problem, then 2 epochs of a spied SGD passed in, other include_biases."""
    import numpy as np
    import torch

    from labkit import l2reg

    fields = small_problem(rng)
    cfg = l2reg.L2Config(**fields)
    stack = l2reg.stack_models(l2reg.make_datasets(cfg), cfg.lams)
    seeds = [int(s) for s in rng.integers(0, 10_000, size=len(stack.kinds))]
    model = l2reg.StackedMLP(seeds=seeds, hidden=cfg.hidden)
    with LoopRecorder(ns, model) as rec:
        costs = ns["train"](model, stack, cfg, progress=False)
    out = {"costs": np.asarray(costs, dtype=np.float64), "watch": rec.summary(), "params": weights_of(model)}
    model = l2reg.StackedMLP(seeds=seeds, hidden=cfg.hidden)
    spy = OptimizerSpy(torch.optim.SGD(model.parameters(), lr=0.3), model.parameters(), split=model.n_models)
    sgd_cfg = l2reg.L2Config(**{**fields, "epochs": 2, "include_biases": not cfg.include_biases})
    with LoopRecorder(ns, model) as rec:
        ns["train"](model, stack, sgd_cfg, progress=False, optimizer=spy)
    return {
        **out,
        "sgd_watch": rec.summary(),
        "sgd_params": weights_of(model),
        **spy.evidence(),
        "grad_norms": np.asarray(spy.grad_norms, dtype=np.float64),
    }


# q4's recorded steps of the card, judged when seen (a loop calling l2reg.minibatches isn't):
# (key of the summary, the count that says whether it was seen, what, the card's rule, the hint with your value and
# the expected one)
Q4_STEPS_SEEN = [
    (
        "pen_m",
        "pen_calls",
        "the penalty's m",
        "penalty",
        "called l2_penalty with m = {}, expected {} (the number of training examples, not the batch size)",
    ),
    (
        "pen_names",
        "pen_calls",
        "penalised tensors",
        "penalty",
        "penalised {}, expected {} (model.penalised(include_biases))",
    ),
    (
        "shuffling",
        "epochs_seen",
        "one shuffling generator seeded with cfg.shuffle_seed",
        "shuffle",
        "drew its batches from {0[0]} generator(s) seeded {0[1]}; expected {1[0]} seeded {1[1]}, created once before "
        "the epochs",
    ),
]


@judge("q4_train")
def trains_like_the_card(got, ref, ctx):
    c = small_problem(ctx.rng("q4_train"))
    steps = value(got, "steps")
    stale = value(got, "unzeroed")
    names = [f"{kind}, λ = {lam:g}" for kind in ("gtz", "xor") for lam in c["lams"]]  # l2reg.stack_models' order

    def run(include_biases):
        return (
            f"{len(names)} models, {c['n_train']} points, {c['hidden']} hidden units, batch size "
            f"{c['batch_size']}, include_biases = {include_biases}"
        )

    adam = f"Adam (the default), {c['epochs']} epochs, {run(c['include_biases'])}"
    sgd = f"SGD(lr = 0.3) passed as optimizer, 2 epochs, {run(not c['include_biases'])}"

    def per_epoch(i):
        return f"epoch {i[0]}, model {i[1]} ({names[i[1]]})"

    def per_step(i):
        return f"step {i[0] + 1}, model {i[1]} ({names[i[1]]}), gradient norm"

    checks = [
        same_models(got, ref, "params", "trained parameters", adam, names, 3, "trained"),
        close(
            got,
            ref,
            "costs",
            "per-epoch costs (the mean of each epoch's penalised mini-batch costs)",
            rtol=1e-4,
            atol=1e-5,
            case=adam,
            describe=per_epoch,
            weight=2,
            rule="costs",
        ),
        same_models(got, ref, "sgd_params", "training with the optimizer passed in", sgd, names, 2, "optimizer"),
        check(
            steps == ref["steps"],
            "one step of the given optimizer per mini-batch",
            f"{sgd}: your train() took {steps} steps of the optimizer passed in, expected {ref['steps']} (use "
            "`optimizer` if given)",
            rule="optimizer",
        ),
    ]
    if steps:
        checks += [
            check(
                stale == 0,
                "gradients zeroed before each step",
                f"{sgd}: {stale} of your {steps} steps used "
                "gradients accumulated over earlier mini-batches (zero them before each backward)",
                weight=0.5,
                rule="zero_grad",
            ),
            close(
                got,
                ref,
                "grad_norms",
                "gradient of the summed cost at the first steps",
                rtol=1e-3,
                atol=1e-6,
                case=sgd,
                weight=0.5,
                describe=per_step,
                rule="sum_of_costs",
            ),
        ]
    runs = ((value(got, "watch"), ref["watch"], adam), (value(got, "sgd_watch"), ref["sgd_watch"], sgd))
    for watch, want, case in runs:
        for key, seen, what, rule, hint in Q4_STEPS_SEEN:
            if value(watch, seen):
                checks.append(
                    check(
                        value(watch, key) == want[key],
                        f"{what} ({case})",
                        f"{case}: your train() " + hint.format(value(watch, key), want[key]),
                        weight=0.5,
                        rule=rule,
                    )
                )
    return checks


@probe("q5_run_experiment", uses=["q4_train"])
def runs_a_small_experiment(ns, rng):
    import numpy as np

    from labkit import l2reg

    def initial_weights(args):
        return weights_of(args["model"]) if "model" in args else {}

    with Recorder(ns, {"train": initial_weights}) as rec:
        out = ns["run_experiment"](l2reg.L2Config(**small_problem(rng, experiment=True)), progress=False)
    model = out["model"]
    starts = rec.calls["train"]
    measures = {k: np.asarray(out[k], dtype=np.float64) for k in ("heldout_accuracy", "train_accuracy", "weight_norm")}
    return {**measures, "params": weights_of(model), "train_calls": len(starts), "init": starts[0] if starts else {}}


def measurements(got, cfg, shape) -> dict:
    """q5: held-out and training accuracies and the weight norm of the trained weights ``got`` reports, measured here
    on l2reg's data."""
    import torch

    from labkit import l2reg

    W1, b1, W2, b2 = (torch.as_tensor(array(value(got, "params"), n), dtype=torch.float32) for n in NAMES)
    stack = l2reg.stack_models(l2reg.make_datasets(cfg), cfg.lams)
    grid = l2reg.heldout_grid(cfg.grid_side, cfg.box)

    def accuracy(x, y):
        h = torch.sigmoid(torch.baddbmm(b1, x.expand(len(stack.kinds), -1, -1) if x.dim() == 2 else x, W1))
        return ((torch.baddbmm(b2, h, W2).squeeze(-1) > 0).float() == y).double().mean(1).reshape(shape).numpy()

    heldout = accuracy(grid.x, torch.stack([torch.as_tensor(l2reg.label(kind, grid.x)) for kind in stack.kinds]))
    norm = torch.sqrt(W1.double().pow(2).sum((1, 2)) + W2.double().pow(2).sum((1, 2))).reshape(shape).numpy()
    return {"heldout_accuracy": heldout, "train_accuracy": accuracy(stack.x, stack.y), "weight_norm": norm}


@judge("q5_run_experiment")
def experiment_measures_its_models(got, ref, ctx):
    from labkit import l2reg

    cfg = l2reg.L2Config(**small_problem(ctx.rng("q5_run_experiment"), experiment=True))
    names = [f"{d}, λ = {lam:g}" for d in l2reg.LABELLINGS for lam in cfg.lams]
    side = cfg.grid_side
    remeasured = {}
    shape = (len(l2reg.LABELLINGS), len(cfg.lams))
    case = f"{cfg.n_train} points per dataset, λ = {', '.join(f'{v:g}' for v in cfg.lams)}, init seed {cfg.init_seed}"
    trained = same_models(
        got, ref, "params", "the trained models", f"{case}, a {side}×{side} held-out grid", names, 3, "trained"
    )

    def model_of(i):
        return f"model {names[i[0] * len(cfg.lams) + i[1]]}"

    def measured(key, what, where, tol, weight, rule):  # what you report vs what your trained weights give
        remeasured.update(remeasured or measurements(got, cfg, shape))  # once, by the first of these checks to get here
        return close(
            got,
            remeasured,
            key,
            what,
            rtol=0,
            atol=tol or 1e-4 * (1 + abs(remeasured[key]).max()),
            case=f"{case}; expected: your trained weights measured {where}",
            weight=weight,
            rule=rule,
            describe=model_of,
        )

    measures = [  # (key = the card's rule, what, where the judge measured your trained weights, tolerance (None: the
        # default), weight)
        ("heldout_accuracy", "held-out accuracy on the clean grid", f"on the {side}×{side} grid", 2.5 / side**2, 2),
        ("train_accuracy", "training accuracy on the noisy points", "on its training points", 1.5 / cfg.n_train, 1),
        ("weight_norm", "weight norm (weights only)", "as √ of the sum of squares of W1 and W2", None, 1),
    ]
    checks = []
    for key, what, where, tol, weight in measures:
        rule = {"heldout_accuracy": "heldout"}.get(key, key)
        measure = functools.partial(measured, key, what, where, tol, weight, rule)
        checks += guard(what, measure, weight=weight, rule=rule)
    if not trained.passed:  # measurements of other models than the experiment's earn nothing (one line)
        checks = [
            check(
                False,
                "the measurements",
                "not scored: your trained models are not the experiment's (see 'the trained models')",
                weight=sum(c.weight for c in checks),
                rule="trained",
            )
        ]
    calls = value(got, "train_calls")
    once = check(
        calls == 1,
        "all models trained together by one train() call",
        f"{case}: your run_experiment called train() {calls} time(s), expected once",
        weight=0.5,
        rule="one_train_call",
    )
    initial = []
    if calls:
        initial = [
            same_models(
                got,
                ref,
                "init",
                "the models' initial weights (one init seed per dataset)",
                f"{case}, before training",
                names,
                1,
                "init",
            )
        ]
    return [trained, *checks, once, *initial]
