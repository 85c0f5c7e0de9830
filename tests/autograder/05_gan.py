"""Hidden checks of lesson 05 (a GAN on digits), on the authoring kit. Instructor-only: never shipped.
Each probe builds its own small networks, so an exercise is judged alone (gan_step with the reference losses
and spied optimisers); judges take the case from the reference evidence or redraw it, never the student's."""

from labkit.grader.authoring import (
    OptimizerSpy,
    all_of,
    check,
    close,
    fmt,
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


@kernel
class GradAt(OptimizerSpy):
    """OptimizerSpy that also records the OTHER network's Σ|grad| at each step (did this loss reach it?)."""

    def __init__(self, opt, other):
        super().__init__(opt, keep=3)
        self.other = other
        self.other_grads = []

    @staticmethod
    def grad_sum(net):  # float64; 0 where there is no gradient
        return sum(float(p.grad.double().abs().sum()) for p in net.parameters() if p.grad is not None)

    def step(self, closure=None):
        self.other_grads.append(self.grad_sum(self.other))
        return super().step(closure)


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
        with torch.no_grad():
            for p in net.parameters():
                p.copy_(torch.as_tensor(weights.normal(0, 0.5, tuple(p.shape)), dtype=torch.float32))
            out[name] = net(torch.as_tensor(inputs[name], dtype=torch.float32))
    return out


def sample_and_pixel(i):
    return f"sample {i[0]}" + (f", pixel {i[1]}" if len(i) > 1 else "")


@judge("q1_networks")
def networks_match(got, ref, ctx):
    z, h, b = ref["case"]
    checks = []
    for key, who, case in (
        ("g", "generator", f"Generator({z}, {h}) on {b} latent vectors"),
        ("d", "discriminator", f"Discriminator({h}) on {b} images"),
    ):
        shapes = value(got, key + "_shapes")
        checks += [
            check(
                shapes == ref[key + "_shapes"],
                f"the {who}'s parameter shapes",
                f"{case}: your parameters have shapes {shapes}, the card's layers give {ref[key + '_shapes']}",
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
                central=True,
            ),
        ]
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
    for key, what, weight in (
        ("d", "L_D (equation 3)", 2),
        ("ns", "non-saturating L_G, the default (equation 5)", 2),
        ("sat", "saturating L_G, saturating=True (equation 4)", 1),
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
            close(got, ref, key, what, rtol=1e-4, atol=1e-6, case=case, weight=weight, central=True)
            if not err
            else check(False, what, f"{case}: autograd could not use your loss ({err})", weight=weight, central=True),
            all_of(grads, f"gradient of {what} w.r.t. the logits", weight=weight / 2, central=True),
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
            check(mine.get("type") == "Adam", f"{who} is Adam", f"{case}: yours is a {mine.get('type')}", central=True),
            check(
                mine.get("params") == want["params"],
                f"{who} holds exactly its network's parameters",
                f"{case}: yours holds {mine.get('params')}, expected {want['params']}",
                weight=2,
                central=True,
            ),
            check(
                mine.get("lr") == want["lr"]
                and [list(b) for b in mine.get("betas", [])] == [list(b) for b in want["betas"]],
                f"{who}'s lr and betas",
                f"{case}: yours has lr {mine.get('lr')}, betas {mine.get('betas')}",
                central=True,
            ),
        ]
    return checks


# ---------------------------------------------------------------- q4: the alternating step
@probe("q4_gan_step", uses=["q2_gan_losses"])
def three_spied_steps(ns, rng):
    import torch

    z_dim = int(rng.integers(2, 6))
    hidden = int(rng.integers(8, 17))
    b = int(rng.integers(6, 17))
    G, D = small_nets(rng, z_dim, hidden)
    opt_g = GradAt(torch.optim.SGD(G.parameters(), lr=0.05), D)
    opt_d = GradAt(torch.optim.SGD(D.parameters(), lr=0.05), G)
    gen = torch.Generator().manual_seed(int(rng.integers(1 << 30)))
    reals = torch.as_tensor(rng.uniform(-1, 1, (3, b, 64)), dtype=torch.float32)
    out = {"case": [z_dim, hidden, b], "returned": [], "left": []}
    for k, saturating in enumerate((False, True, False)):
        out["left"].append(GradAt.grad_sum(G))  # what G's own previous step left in its .grad
        r = ns["gan_step"](G, D, opt_g, opt_d, reals[k], z_dim, gen, saturating=saturating)
        out["returned"].append(
            [
                float(r[key]) if isinstance(r, dict) and key in r else float("nan")
                for key in ("d_loss", "g_loss", "d_real", "d_fake")
            ]
        )
    return {
        **out,
        "g": params_of(G),
        "d": params_of(D),
        "spy_g": opt_g.evidence(),
        "spy_d": opt_d.evidence(),
        "norm_g": opt_g.grad_norms,
        "norm_d": opt_d.grad_norms,
        "g_at_d": opt_d.other_grads,
    }


def call_and_output(i):
    return f"call {i[0] + 1}, {('d_loss', 'g_loss', 'd_real', 'd_fake')[i[1]]}"


def call_number(i):
    return f"call {i[0] + 1}"


def call_and_saturating(i):
    return f"call {i[0] + 1} (saturating = {i[0] == 1})"


@judge("q4_gan_step")
def step_matches(got, ref, ctx):
    case = "three calls (saturating = False, True, False), z_dim {}, hidden {}, batches of {}, SGD(lr = 0.05)".format(
        *ref["case"]
    )
    left = ref["left"]
    g_at_d = value(got, "g_at_d") or []
    leaked = [k + 1 for k, g in enumerate(g_at_d) if k < len(got.get("left", [])) and g not in (0.0, got["left"][k])]
    checks = [
        same_tensors(got, ref, k, f"the {who} after three steps", names=NET, case=case, weight=2, central=True)
        for k, who in (("g", "generator"), ("d", "discriminator"))
    ]
    for key, who in (("spy_d", "opt_d"), ("spy_g", "opt_g")):
        s = value(got, key) or {}
        checks.append(
            check(
                s.get("steps") == 3 and s.get("unzeroed") == 0,
                f"{who} zeroed and stepped once per call",
                f"{case}: {who} took {s.get('steps')} steps, {s.get('unzeroed')} of them on gradients not "
                "zeroed since the previous step (expected 3, 0)",
                central=True,
            )
        )
    checks.append(
        close(
            got,
            ref,
            "returned",
            "the returned d_loss, g_loss, d_real, d_fake",
            rtol=1e-4,
            atol=1e-6,
            case=case,
            describe=call_and_output,
            central=True,
        )
    )
    checks += [
        check(
            len(g_at_d) == len(left) and not leaked,
            "D's loss puts no gradient into G (fake detached)",
            f"{case}: at D's step in call(s) {leaked or '?'} G's .grad had changed — D's loss reached G",
            central=True,
        ),
        close(
            got,
            ref,
            "norm_d",
            "gradient norm at D's steps",
            rtol=1e-3,
            atol=1e-6,
            case=case,
            weight=0.5,
            describe=call_number,
        ),
        close(
            got,
            ref,
            "norm_g",
            "gradient norm at G's steps",
            rtol=1e-3,
            atol=1e-6,
            case=case,
            weight=0.5,
            describe=call_and_saturating,
        ),
    ]
    return checks


# ---------------------------------------------------------------- q5: the grid
@probe("q5_sample_grid")
def grid_of_a_drawn_generator(ns, rng):
    import torch

    # rows ≥ 2: with one row, a grid filled column by column equals the right one; rows ≠ cols: a swap shows
    rows = int(rng.integers(2, 5))
    z_dim = int(rng.integers(2, 6))
    cols = rows + int(rng.integers(1, 3))
    G = small_nets(rng, z_dim, 8)[0]
    before = params_of(G)
    images, grid = ns["sample_grid"](G, rows, cols, z_dim, torch.Generator().manual_seed(int(rng.integers(1 << 30))))
    return {
        "images": images,
        "grid": grid,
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
            central=True,
            describe=sample_and_pixel_of_image,
        ),
        close(got, ref, "grid", "the tiled grid", rtol=1e-4, atol=1e-4, case=case, central=True, describe=grid_cell),
        check(
            value(got, "changed") is False, "G left unchanged", f"{case}: sampling changed G's parameters", weight=0.5
        ),
    ]


# ---------------------------------------------------------------- q6: quality and diversity
@probe("q6_sample_quality")
def scores_of_drawn_sets(ns, rng):
    import numpy as np

    from labkit import gan

    d = int(rng.integers(3, 9))
    a = rng.normal(size=(int(rng.integers(30, 80)), d)) @ rng.normal(size=(d, d)) + rng.normal(size=d)
    b = rng.normal(size=(int(rng.integers(30, 80)), d)) * rng.uniform(0.2, 2.0, d)
    few = np.repeat(rng.normal(size=(3, d)), 20, axis=0) + 1e-2 * rng.normal(size=(60, d))
    fd = ns["frechet_distance"]
    out = {"fd": [fd(a, b), fd(b, a), fd(a, a)], "fd_few": fd(few, a), "case": [d, len(a), len(b)]}
    images, labels = gan.digits()
    clf = gan.trusted_classifier()
    right = clf.predict(images) == labels
    digits = rng.choice(10, 3, replace=False)
    counts = (60, 35, 5)  # the last one exactly at min_share = 0.05
    pick = np.concatenate([np.flatnonzero(right & (labels == c))[:n] for c, n in zip(digits, counts)])
    real_features = clf.features(images[rng.choice(len(images), 400, replace=False)])
    noise = rng.uniform(0, 16, (50, 8, 8))
    for key, q in (
        ("mix", ns["sample_quality"](images[pick], real_features, clf)),
        ("noise", ns["sample_quality"](noise, real_features, clf, min_share=0.1)),
    ):
        out.update({f"{key}_{k}": q.get(k) if isinstance(q, dict) else None for k in ("fid", "shares", "coverage")})
    return {**out, "digits": digits.tolist()}


def pair_of_clouds(i):
    return ("d(a, b)", "d(b, a)", "d(a, a)")[i[0]]


def digit(i):
    return f"digit {i[0]}"


@judge("q6_sample_quality")
def scores_match(got, ref, ctx):
    d, na, nb = ref["case"]  # feature dimension, sizes of the two clouds
    mix = "60 images of digit {}, 35 of {}, 5 of {} (a share of exactly min_share = 0.05)".format(*ref["digits"])
    checks = [
        close(
            got,
            ref,
            "fd",
            "Fréchet distance of two Gaussian-like clouds",
            rtol=1e-4,
            atol=1e-6,
            weight=2,
            central=True,
            case=f"{d}-dimensional features, {na} and {nb} points",
            describe=pair_of_clouds,
        ),
        close(
            got,
            ref,
            "fd_few",
            "Fréchet distance of a collapsed cloud (3 points repeated)",
            rtol=1e-3,
            atol=1e-3,
            case=f"{d}-dimensional features, 60 points near 3 centres against {na} points",
            central=True,
        ),
    ]
    for key, case, min_share in (("mix", mix, 0.05), ("noise", "50 images of uniform noise", 0.1)):
        cov = value(got, f"{key}_coverage")
        want = ref[f"{key}_coverage"]
        checks += [
            close(got, ref, f"{key}_fid", "fid of the images' features", rtol=1e-4, atol=1e-4, case=case, central=True),
            close(
                got, ref, f"{key}_shares", "class shares", rtol=1e-6, atol=1e-9, case=case, central=True, describe=digit
            ),
            check(
                cov == want and not isinstance(cov, bool),
                f"coverage with min_share = {min_share}",
                f"{case}: your coverage {cov}, expected {want} (digits with a share of AT LEAST min_share)",
                central=True,
            ),
        ]
    return checks
