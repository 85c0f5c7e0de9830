"""Hidden checks of lesson 05 (a GAN on digits), on the authoring kit. Instructor-only: never shipped.
Each probe builds its own small networks, so an exercise is judged alone (gan_step with the reference losses
and spied optimisers); judges take the case from the reference evidence or redraw it, never the student's."""

import numpy as np

from labkit.grader.authoring import (
    OptimizerSpy,
    all_of,
    check,
    close,
    fmt,
    grad_norm,
    judge,
    kernel,
    params_of,
    probe,
    same_tensors,
    value,
)

GRADING_PARAMETERS = {
    "STEPS": 200,
    "EVAL_EVERY": 100,
    "N_SAMPLES": 200,
    "SAT_STEPS": 60,
    "HEAD_START": 50,
    "COLLAPSE_STEPS": 200,
    "COLLAPSE_SEEDS": 1,
    "TOY_STEPS": 100,
    "SWEEP_SEEDS": 0,
}
CELL_TIMEOUT = 120  # seconds: a cell
NOTEBOOK_TIMEOUT = 300  # all cells
PROBE_TIMEOUT = 60  # a probe
NET = ("W1", "b1", "W2", "b2")  # the probes' two-layer nets, in parameters() order


@kernel
def small_nets(rng, z_dim, hidden):
    """G: z → 64 (tanh), D: 64 → one logit per image, seeded from rng."""
    import torch
    from torch import nn

    torch.manual_seed(int(rng.integers(1 << 30)))
    return (
        nn.Sequential(nn.Linear(z_dim, hidden), nn.LeakyReLU(0.2), nn.Linear(hidden, 64), nn.Tanh()),
        nn.Sequential(nn.Linear(64, hidden), nn.LeakyReLU(0.2), nn.Linear(hidden, 1), nn.Flatten(0)),
    )


# ---------------------------------------------------------------- q1: the networks
@probe("q1_networks")
def networks_with_grader_weights(ns, rng):
    import numpy as np
    import torch

    z_dim = int(rng.integers(2, 9))
    hidden = int(rng.integers(4, 17))
    b = int(rng.integers(3, 9))
    inputs = {"g": rng.normal(0, 2, (b, z_dim)), "d": rng.uniform(-1, 1, (b, 64))}
    out = {"case": [z_dim, hidden, b]}
    nets = (("g", ns["Generator"](z_dim, hidden)), ("d", ns["Discriminator"](hidden)))
    for name, net in nets:
        weights = np.random.default_rng(int(rng.integers(1 << 30)))
        out[name + "_shapes"] = [list(p.shape) for p in net.parameters()]
        x = torch.as_tensor(inputs[name], dtype=torch.float32)
        with torch.no_grad():
            for p in net.parameters():  # by parameters() order, as the card says
                p.copy_(torch.as_tensor(weights.normal(0, 0.5, tuple(p.shape)), dtype=torch.float32))
            y = net(x)
            out[name] = y
            out[name + "_dtype"] = str(getattr(y, "dtype", type(y).__name__))
            one = net(x[:1])  # a batch of one, always: (1,) for D, not a 0-dim tensor
            out[name + "_one"] = one
            out[name + "_one_shape"] = list(getattr(one, "shape", [-1]))  # the evidence's arrays are ≥ 1-d
    return out


def sample_and_pixel(i):
    return f"sample {i[0]}" + (f", pixel {i[1]}" if len(i) > 1 else "")


@judge("q1_networks")
def networks_match(got, ref, ctx):
    z, h, b = ref["case"]
    checks = []
    for key, who, case, out_rule in (
        ("g", "generator", f"Generator({z}, {h}) on {b} latent vectors", "g_output"),
        ("d", "discriminator", f"Discriminator({h}) on {b} images", "d_logits"),
    ):
        shapes = value(got, key + "_shapes")
        dtype = value(got, key + "_dtype")
        checks += [
            check(
                shapes == ref[key + "_shapes"],
                f"the {who}'s parameter shapes, in parameters() order",
                f"{case}: your parameters have shapes {shapes}, the card's layers give {ref[key + '_shapes']}",
                rule="params",
            ),
            close(
                got,
                ref,
                key,
                f"the {who}'s output with grader-set weights",
                rtol=1e-4,
                atol=1e-5,
                case=case,
                describe=sample_and_pixel,
                weight=2,
                rule=out_rule,
            ),
            check(
                dtype == ref[key + "_dtype"],
                f"the {who}'s output dtype",
                f"{case}: your output is {dtype}, expected {ref[key + '_dtype']}",
                weight=0.5,
                rule=out_rule,
            ),
        ]
    one = "a batch of ONE image (B = 1)"
    shape = value(got, "d_one_shape")
    checks.append(
        check(
            shape == ref["d_one_shape"],
            "the discriminator's output shape for a batch of one image",
            f"Discriminator({h}) on {one}: your logits have shape {tuple(shape or ())}, expected "
            f"{tuple(ref['d_one_shape'])} — drop only the last dimension",
            rule="d_shape",
        )
    )
    checks.append(
        close(
            got,
            ref,
            "d_one",
            "the discriminator's logits of a batch of one image: shape (1,)",
            rtol=1e-4,
            atol=1e-5,
            case=f"Discriminator({h}) on {one}",
            rule="d_shape",
        )
    )
    checks.append(
        close(
            got,
            ref,
            "g_one",
            "the generator's output for one latent vector: shape (1, 64)",
            rtol=1e-4,
            atol=1e-5,
            case=f"Generator({z}, {h}) on one latent vector",
            weight=0.5,
            rule="g_output",
        )
    )
    return checks


# ---------------------------------------------------------------- q2: the losses
@kernel
def draw_logits(rng):
    """Real and generated logits, the first two of each ±100 (confidently right and confidently wrong)."""
    real = rng.normal(0, 3, int(rng.integers(3, 9)))
    fake = rng.normal(0, 3, int(rng.integers(3, 9)))
    real[:2] = (100.0, -100.0)
    fake[:2] = (-100.0, 100.0)
    return real, fake


@probe("q2_gan_losses")
def losses_and_gradients(ns, rng):
    import torch

    real, fake = (torch.tensor(a, dtype=torch.float32, requires_grad=True) for a in draw_logits(rng))

    def discriminator():  # a loss, and the logits it is differentiated by
        return ns["discriminator_loss"](real, fake), (real, fake)

    def non_saturating():
        return ns["generator_loss"](fake), (fake,)

    def saturating():
        return ns["generator_loss"](fake, saturating=True), (fake,)

    forms = {"d": discriminator, "ns": non_saturating, "sat": saturating}
    out = {}
    for key, form in forms.items():
        try:
            loss, inputs = form()
            out[key] = loss.detach()
            out.update({f"{key}_grad{i}": g for i, g in enumerate(torch.autograd.grad(loss, inputs))})
        except NotImplementedError:
            raise
        except (TypeError, AttributeError, RuntimeError) as exc:  # not a differentiable tensor: judged as missing
            out[key + "_error"] = f"{type(exc).__name__}: {exc}"[:200]
    return out


def logit(kind, logits):
    """``describe`` of a gradient w.r.t. ``logits``: the logit's value."""

    def describe(i):
        return f"{kind} logit {logits[i[0]]:.3g}"

    return describe


@judge("q2_gan_losses")
def losses_match(got, ref, ctx):
    real, fake = draw_logits(ctx.rng("q2_gan_losses"))
    case = f"{len(real)} real logits {fmt(real)} and {len(fake)} generated logits {fmt(fake)}"
    which = [logit("real", real), logit("generated", fake)]
    checks = []
    for key, what, weight, rule in (
        ("d", "L_D (equation 3)", 2, "l_d"),
        ("ns", "non-saturating L_G, the default (equation 5)", 2, "ns_loss"),
        ("sat", "saturating L_G, saturating=True (equation 4)", 1, "sat_loss"),
    ):
        err = value(got, key + "_error")
        grads = [
            close(
                got,
                ref,
                f"{key}_grad{i}",
                f"gradient of {what}",
                rtol=1e-4,
                atol=1e-6,
                case=case,
                describe=which[1 if key != "d" else i],
            )
            for i in range(2 if key == "d" else 1)
        ]
        checks += [
            close(got, ref, key, what, rtol=1e-4, atol=1e-6, case=case, weight=weight, rule=rule)
            if not err
            else check(False, what, f"{case}: autograd could not use your loss ({err})", weight=weight, rule=rule),
            all_of(
                grads,
                f"gradient of {what} w.r.t. the logits, ±100 included",
                weight=weight / 2,
                suffix=" — compute it from the logits (softplus), never as the log of a sigmoid",
                rule="stable",
            ),
        ]
    return checks


# ---------------------------------------------------------------- q3: the optimisers
@probe("q3_optimizers")
def optimizers_of_two_nets(ns, rng):
    from labkit.gan import GANConfig

    G, D = small_nets(rng, 3, 5)
    cfg = GANConfig(
        lr_g=round(float(rng.uniform(1e-4, 1e-2)), 6),
        lr_d=round(float(rng.uniform(1e-4, 1e-2)), 6),
        betas=(round(float(rng.uniform(0.1, 0.9)), 3), 0.99),
    )
    names = {**{id(p): f"G.{n}" for n, p in G.named_parameters()}, **{id(p): f"D.{n}" for n, p in D.named_parameters()}}
    out = {"case": [cfg.lr_g, cfg.lr_d, list(cfg.betas)]}
    for key, opt in zip(("g", "d"), ns["make_optimizers"](G, D, cfg)):
        groups = getattr(opt, "param_groups", [])
        out[key] = {
            "type": type(opt).__name__,
            "params": sorted(names.get(id(p), "?") for g in groups for p in g["params"]),
            "lr": sorted({float(g["lr"]) for g in groups}),
            "betas": sorted({tuple(g.get("betas", ())) for g in groups}),
        }
    return out


@judge("q3_optimizers")
def optimizers_match(got, ref, ctx):
    lr_g, lr_d, betas = ref["case"]
    checks = []
    for key, who in (("g", "opt_g"), ("d", "opt_d")):
        mine = value(got, key) or {}
        want = ref[key]
        case = f"{who} for cfg lr_g = {lr_g:g}, lr_d = {lr_d:g}, betas = {tuple(betas)}"
        checks += [
            check(mine.get("type") == "Adam", f"{who} is Adam", f"{case}: yours is a {mine.get('type')}", rule="adam"),
            check(
                mine.get("params") == want["params"],
                f"{who} holds exactly its network's parameters",
                f"{case}: yours holds {mine.get('params')}, expected {want['params']}",
                weight=2,
                rule="own_params",
            ),
            check(
                mine.get("lr") == want["lr"]
                and [list(b) for b in mine.get("betas", [])] == [list(b) for b in want["betas"]],
                f"{who}'s lr and betas",
                f"{case}: yours has lr {mine.get('lr')}, betas {mine.get('betas')}",
                rule="settings",
            ),
        ]
    return checks


# ---------------------------------------------------------------- q4: the alternating step
@kernel
class StepLog(OptimizerSpy):
    """An OptimizerSpy whose every step goes into a log shared by both players' optimisers: who stepped, the
    norm of its own gradient, the OTHER network's parameters and summed |gradient| at that moment, and its own
    parameters after the step (so the judge sees who is stepped when, on which gradient, and what changes)."""

    def __init__(self, opt, who, own, other, log):
        super().__init__(opt, keep=3)
        self.who, self.own, self.other, self.log = who, own, other, log

    @staticmethod
    def flat(net):
        import torch

        return torch.cat([p.detach().double().reshape(-1) for p in net.parameters()])

    @staticmethod
    def grad_sum(net):  # float64; 0 where there is no gradient
        return sum(float(p.grad.double().abs().sum()) for p in net.parameters() if p.grad is not None)

    def step(self, closure=None):
        entry = {
            "who": self.who,
            "grad": grad_norm(list(self.own.parameters())),
            "other": self.flat(self.other),
            "other_grad": self.grad_sum(self.other),
        }
        result = super().step(closure)
        entry["after"] = self.flat(self.own)
        if len(self.log) < 40:
            self.log.append(entry)
        return result


@probe("q4_gan_step", uses=["q2_gan_losses"])
def three_spied_steps(ns, rng):
    import torch

    z_dim = int(rng.integers(2, 6))
    hidden = int(rng.integers(8, 17))
    b = int(rng.integers(6, 17))
    G, D = small_nets(rng, z_dim, hidden)
    log = []
    opt_g = StepLog(torch.optim.SGD(G.parameters(), lr=0.05), "g", G, D, log)
    opt_d = StepLog(torch.optim.SGD(D.parameters(), lr=0.05), "d", D, G, log)
    reals = torch.as_tensor(rng.uniform(-1, 1, (3, b, 64)), dtype=torch.float32)
    zs = torch.as_tensor(rng.normal(0, 1, (3, b, z_dim)), dtype=torch.float32)
    out = {"case": [z_dim, hidden, b], "returned": [], "floats": []}
    keys = ("d_loss", "g_loss", "d_real", "d_fake")
    for k, saturating in enumerate((False, True, False)):
        log.append({"who": "call", "g": StepLog.flat(G), "d": StepLog.flat(D), "g_grad": StepLog.grad_sum(G)})
        r = ns["gan_step"](G, D, opt_g, opt_d, reals[k].clone(), zs[k].clone(), saturating=saturating)
        r = r if isinstance(r, dict) else {}
        out["returned"].append(
            [float(r[key]) if isinstance(r.get(key), (int, float)) else float("nan") for key in keys]
        )
        out["floats"].append([key for key in keys if type(r.get(key)) is float])
    return {**out, "g": params_of(G), "d": params_of(D), "log": log}


def calls_of(log):
    """The step log split at each call's marker: [(marker, [the steps taken in that call])]."""
    calls = []
    for e in log if isinstance(log, list) else []:
        if isinstance(e, dict) and e.get("who") == "call":
            calls.append((e, []))
        elif isinstance(e, dict) and calls:
            calls[-1][1].append(e)
    return calls


def same(a, b):
    return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b)


def order_problem(calls):
    """Why the steps were not one of opt_d then one of opt_g per call, with D unchanged after its step."""
    if len(calls) != 3:
        return f"the probe saw {len(calls)} calls' records, expected 3"
    for k, (_, steps) in enumerate(calls):
        who = [e.get("who") for e in steps]
        if who != ["d", "g"]:
            named = ["opt_d" if w == "d" else "opt_g" for w in who]
            return f"call {k + 1}: your optimisers stepped in the order {named}, expected ['opt_d', 'opt_g']"
        if not same(steps[1].get("other"), steps[0].get("after")):
            return f"call {k + 1}: D changed between opt_d's step and opt_g's step (G's step updated D)"
    return ""


def detach_problem(calls):
    """Why D's step did not leave G alone (parameters, or .grad changed since the call began)."""
    for k, (start, steps) in enumerate(calls):
        at_d = next((e for e in steps if e.get("who") == "d"), None)
        if at_d is None:
            return f"call {k + 1}: opt_d never stepped"
        if not same(at_d.get("other"), start.get("g")):
            return f"call {k + 1}: when opt_d stepped, G's parameters had changed since the call began"
        if at_d.get("other_grad") not in (0.0, start.get("g_grad")):
            return (
                f"call {k + 1}: when opt_d stepped, G's .grad had changed since the call began (summed |grad| "
                f"{start.get('g_grad'):.4g} → {at_d.get('other_grad'):.4g}): D's loss reached G — the generated "
                "images were not detached for D's step"
            )
    return ""


def step_norms(calls, who):
    """The gradient norm at each step of ``who`` ('d' or 'g'), in order."""
    return [float(e.get("grad", float("nan"))) for _, steps in calls for e in steps if e.get("who") == who]


def opt_d_step(i):
    return f"opt_d's step in call {i[0] + 1}"


def opt_g_step(i):
    return f"opt_g's step in call {i[0] + 1} (saturating = {i[0] == 1})"


def call_and_output(i):
    return f"call {i[0] + 1}, {('d_loss', 'g_loss', 'd_real', 'd_fake')[i[1]]}"


@judge("q4_gan_step")
def step_matches(got, ref, ctx):
    case = "three calls (saturating = False, True, False), z_dim {}, hidden {}, batches of {}, SGD(lr = 0.05)".format(
        *ref["case"]
    )
    calls, ref_calls = calls_of(value(got, "log")), calls_of(ref["log"])
    norms = {"norm_d": step_norms(calls, "d"), "norm_g": step_norms(calls, "g")}
    ref_norms = {"norm_d": step_norms(ref_calls, "d"), "norm_g": step_norms(ref_calls, "g")}
    order, leak = order_problem(calls), detach_problem(calls)
    floats = value(got, "floats") or []
    return [
        check(
            not order,
            "one step of opt_d, then one of opt_g, per call; D unchanged after its step",
            f"{case}: {order}",
            weight=2,
            rule="order",
        ),
        check(not leak, "D's step leaves G alone (parameters and .grad)", f"{case}: {leak}", weight=2, rule="detached"),
        close(
            norms,
            ref_norms,
            "norm_d",
            "the gradient norm at D's steps",
            rtol=1e-3,
            atol=1e-6,
            case=case,
            describe=opt_d_step,
            rule="d_step",
        ),
        same_tensors(
            got, ref, "d", "the discriminator after three calls", names=NET, case=case, weight=2, rule="d_step"
        ),
        close(
            norms,
            ref_norms,
            "norm_g",
            "the gradient norm at G's steps",
            rtol=1e-3,
            atol=1e-6,
            case=case,
            describe=opt_g_step,
            rule="g_step",
        ),
        same_tensors(got, ref, "g", "the generator after three calls", names=NET, case=case, weight=2, rule="g_step"),
        close(
            got,
            ref,
            "returned",
            "the returned d_loss, g_loss, d_real, d_fake",
            rtol=1e-4,
            atol=1e-6,
            case=case,
            describe=call_and_output,
            rule="returns",
        ),
        check(
            floats == [list(ref["floats"][0])] * 3,
            "the returned values are Python floats",
            f"{case}: the Python floats among your returned values were {floats}, expected {list(ref['floats'][0])} "
            "in every call (.item() of a 0-dim tensor)",
            weight=0.5,
            rule="returns",
        ),
    ]


# ---------------------------------------------------------------- q5: the grid
@kernel
def kind_of(x):
    """'numpy float32', 'torch float32', …: what a returned array is."""
    return f"{type(x).__module__.split('.')[0]} {str(getattr(x, 'dtype', '')).replace('torch.', '')}".strip()


@probe("q5_sample_grid")
def grid_of_a_drawn_generator(ns, rng):
    import torch

    # rows ≥ 2: with one row, a grid filled column by column equals the right one; rows ≠ cols: a swap shows
    rows = int(rng.integers(2, 5))
    z_dim = int(rng.integers(2, 6))
    cols = rows + int(rng.integers(1, 3))
    G = small_nets(rng, z_dim, 8)[0]
    z = torch.as_tensor(rng.normal(0, 1, (rows * cols, z_dim)), dtype=torch.float32)
    before = params_of(G)
    images, grid = ns["sample_grid"](G, z.clone(), rows, cols)
    return {
        "images": images,
        "grid": grid,
        "kinds": [kind_of(images), kind_of(grid)],
        "case": [rows, cols, z_dim],
        "changed": any(not torch.equal(a, b) for a, b in zip(before, params_of(G))),
    }


def sample_and_pixel_of_image(i):
    return f"sample {i[0]}" + (f", pixel [{i[1]}, {i[2]}]" if len(i) > 2 else "")


def grid_cell(i):
    return f"row {i[0]}, column {i[1]} (block {i[0] // 8}, {i[1] // 8})" if len(i) == 2 else ""


@judge("q5_sample_grid")
def grid_matches(got, ref, ctx):
    case = "{} × {} samples, z_dim {}".format(*ref["case"])
    kinds = value(got, "kinds")
    return [
        close(
            got,
            ref,
            "images",
            "the sampled images, in pixels",
            rtol=1e-4,
            atol=1e-4,
            case=case,
            weight=2,
            describe=sample_and_pixel_of_image,
            rule="images",
        ),
        close(got, ref, "grid", "the tiled grid", rtol=1e-4, atol=1e-4, case=case, describe=grid_cell, rule="layout"),
        check(
            kinds == ref["kinds"],
            "images and grid are float32 numpy arrays",
            f"{case}: your images and grid are {kinds}, expected {ref['kinds']}",
            weight=0.5,
            rule="arrays",
        ),
        check(value(got, "changed") is False, "G left unchanged", f"{case}: sampling changed G's parameters", weight=0),
    ]


# ---------------------------------------------------------------- q6: quality and diversity
@probe("q6_sample_quality")
def scores_of_drawn_sets(ns, rng):
    import numpy as np

    from labkit import gan

    d = int(rng.integers(3, 9))
    a = rng.normal(size=(int(rng.integers(30, 80)), d)) @ rng.normal(size=(d, d)) + rng.normal(size=d)
    b = rng.normal(size=(int(rng.integers(30, 80)), d)) * rng.uniform(0.2, 2.0, d)
    few = np.repeat(rng.normal(size=(2, d)), 30, axis=0)  # collapsed: 2 points repeated, a singular covariance
    fd = ns["frechet_distance"]
    same = fd(a, b)
    out = {
        "fd": [same, fd(b, a), fd(a, a)],
        "fd_float": type(same) is float,
        "fd_few": [fd(few, a), fd(a, few)],
        "case": [d, len(a), len(b)],
    }
    images, labels = gan.digits()
    clf = gan.trusted_classifier()
    right = clf.predict(images) == labels
    digits = rng.choice(9, 3, replace=False)  # never digit 9: an absent class must still have its share
    counts = (60, 35, 5)  # the last one exactly at min_share = 0.05
    pick = np.concatenate([np.flatnonzero(right & (labels == c))[:n] for c, n in zip(digits, counts)])
    real_features = clf.features(images[rng.choice(len(images), 400, replace=False)])
    noise = rng.uniform(0, 16, (50, 8, 8))
    for key, q in (
        ("mix", ns["sample_quality"](images[pick], real_features, clf)),
        ("mix40", ns["sample_quality"](images[pick], real_features, clf, min_share=0.4)),
        ("noise", ns["sample_quality"](noise, real_features, clf, min_share=0.1)),
    ):
        out.update({f"{key}_{k}": q.get(k) if isinstance(q, dict) else None for k in ("fid", "shares", "coverage")})
        shares = q.get("shares") if isinstance(q, dict) else None
        out[key + "_kind"] = f"{type(shares).__module__.split('.')[0]} {getattr(shares, 'dtype', '')}"
    return {**out, "digits": digits.tolist()}


def pair_of_clouds(i):
    return ("d(a, b)", "d(b, a)", "d(a, a)")[i[0]]


def collapsed_order(i):
    return ("d(collapsed, a)", "d(a, collapsed)")[i[0]]


def digit(i):
    return f"digit {i[0]}"


@judge("q6_sample_quality")
def scores_match(got, ref, ctx):
    d, na, nb = ref["case"]  # feature dimension, sizes of the two clouds
    mix = "60 images of digit {}, 35 of {}, 5 of {} (a share of exactly min_share = 0.05)".format(*ref["digits"])
    clouds = f"{d}-dimensional features, {na} and {nb} points"
    checks = [
        close(
            got,
            ref,
            "fd",
            "Fréchet distance of two Gaussian-like clouds",
            rtol=1e-4,
            atol=1e-6,
            weight=2,
            case=clouds,
            describe=pair_of_clouds,
            rule="frechet",
        ),
        check(
            value(got, "fd_float") is True,
            "frechet_distance returns a Python float",
            f"{clouds}: your distance is not a Python float (float(...) of the result)",
            weight=0.5,
            rule="frechet",
        ),
        close(
            got,
            ref,
            "fd_few",
            "Fréchet distance of a collapsed cloud (2 points repeated)",
            rtol=1e-3,
            atol=1e-3,
            case=f"{d}-dimensional features, 60 copies of 2 points (a singular covariance) and {na} points",
            describe=collapsed_order,
            rule="degenerate",
        ),
    ]
    for key, case, min_share in (
        ("mix", mix, 0.05),
        ("mix40", mix.replace("(a share of exactly min_share = 0.05)", "with min_share = 0.4"), 0.4),
        ("noise", "50 images of uniform noise", 0.1),
    ):
        cov = value(got, f"{key}_coverage")
        want = ref[f"{key}_coverage"]
        if key != "mix40":
            checks += [
                close(
                    got, ref, f"{key}_fid", "fid of the images' features", rtol=1e-4, atol=1e-4, case=case, rule="fid"
                ),
                close(
                    got,
                    ref,
                    f"{key}_shares",
                    "class shares",
                    rtol=1e-6,
                    atol=1e-9,
                    case=case,
                    describe=digit,
                    rule="shares",
                ),
                check(
                    value(got, f"{key}_kind") == ref[f"{key}_kind"],
                    "shares is a float64 numpy array",
                    f"{case}: your shares are {value(got, f'{key}_kind')}, expected {ref[f'{key}_kind']}",
                    weight=0.5,
                    rule="shares",
                ),
            ]
        checks.append(
            check(
                cov == want and type(cov) is int,
                f"coverage with min_share = {min_share}",
                f"{case}: your coverage {cov!r}, expected {want} (classes with a share of AT LEAST min_share)",
                rule="coverage",
            )
        )
    return checks
