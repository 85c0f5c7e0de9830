"""Public checks of lesson 05 (a GAN on digits): fast, fixed inputs, hints that teach. They run in the
student's kernel and prove nothing; the hidden checks at grading use other inputs."""

from labkit.selfcheck import expect, public_check


def _set_params(net, seed):
    """Every parameter of ``net`` to fixed values (so outputs do not depend on the initialisation)."""
    import torch

    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen) * 0.4)


def _card_forward(params, x, last):
    """The card's MLP, written from its layer list: Linear → LeakyReLU(0.2) → Linear → LeakyReLU(0.2) → Linear."""
    import torch.nn.functional as F

    w1, b1, w2, b2, w3, b3 = params
    h = F.leaky_relu(F.linear(x, w1, b1), 0.2)
    h = F.leaky_relu(F.linear(h, w2, b2), 0.2)
    return last(F.linear(h, w3, b3))


@public_check("q1_networks")
def network_shapes(ns):
    """Generator(3, 5) and Discriminator(5): parameter shapes in the card's order"""
    g = [tuple(p.shape) for p in ns["Generator"](3, 5).parameters()]
    d = [tuple(p.shape) for p in ns["Discriminator"](5).parameters()]
    expect(
        g == [(5, 3), (5,), (5, 5), (5,), (64, 5), (64,)],
        f"Generator(3, 5) has parameters of shapes {g}: expected Linear(3, 5), Linear(5, 5), Linear(5, 64), created in "
        "that order",
    )
    expect(
        d == [(5, 64), (5,), (5, 5), (5,), (1, 5), (1,)],
        f"Discriminator(5) has parameters of shapes {d}: expected Linear(64, 5), Linear(5, 5), Linear(5, 1), in that "
        "order",
    )


@public_check("q1_networks")
def network_outputs(ns):
    """the outputs follow the card's layers: tanh images from G, raw logits (B,) from D, B = 1 included"""
    import torch

    G, D = ns["Generator"](4, 6), ns["Discriminator"](6)
    _set_params(G, 0)
    _set_params(D, 1)
    z = torch.randn(5, 4, generator=torch.Generator().manual_seed(2)) * 3
    with torch.no_grad():
        out, logits = G(z), D(torch.rand(5, 64, generator=torch.Generator().manual_seed(3)) * 2 - 1)
        want_g = _card_forward(list(G.parameters()), z, torch.tanh)
        want_d = _card_forward(
            list(D.parameters()),
            torch.rand(5, 64, generator=torch.Generator().manual_seed(3)) * 2 - 1,
            lambda t: t.squeeze(-1),
        )
    expect(tuple(out.shape) == (5, 64), f"G of a (5, 4) latent batch should have shape (5, 64), got {tuple(out.shape)}")
    expect(
        torch.allclose(out, want_g, atol=1e-5),
        "G's output differs from Linear → LeakyReLU(0.2) → Linear → "
        "LeakyReLU(0.2) → Linear → Tanh with its own parameters",
    )
    expect(tuple(logits.shape) == (5,), f"D of 5 images should return 5 logits, shape (5,), got {tuple(logits.shape)}")
    with torch.no_grad():
        one = D(torch.zeros(1, 64))
    expect(
        tuple(one.shape) == (1,),
        f"D of a batch of ONE image should return shape (1,), got {tuple(one.shape)}: drop only the last dimension "
        "(squeeze() drops the batch dimension too when B = 1)",
    )
    expect(
        torch.allclose(logits, want_d, atol=1e-5),
        "D's logits differ from Linear → LeakyReLU(0.2) → Linear → "
        "LeakyReLU(0.2) → Linear with its own parameters (no sigmoid at the end)",
    )


@public_check("q2_gan_losses")
def losses_of_known_logits(ns):
    """L_D and both generator losses on logits whose values are known"""
    import math

    import torch

    d, g = ns["discriminator_loss"], ns["generator_loss"]

    def sp(u):
        return math.log1p(math.exp(u))

    zero = float(d(torch.zeros(3), torch.zeros(5)))
    expect(
        abs(zero - 2 * math.log(2)) < 1e-5,
        f"with every logit 0 (D = ½ everywhere) L_D is 2·log 2 ≈ 1.386, got {zero:.4f}",
    )
    got = float(d(torch.tensor([2.0, 2.0]), torch.tensor([-1.0, -1.0, -1.0, -1.0])))
    want = sp(-2.0) + sp(-1.0)
    expect(
        abs(got - want) < 1e-5,
        f"real logits 2 and fake logits −1: L_D should be softplus(−2) + softplus(−1) = "
        f"{want:.4f}, got {got:.4f} — real images have label 1, generated label 0, one mean per batch",
    )
    ns_val, sat_val = float(g(torch.tensor([-1.0, -1.0]))), float(g(torch.tensor([-1.0, -1.0]), saturating=True))
    expect(
        abs(ns_val - sp(1.0)) < 1e-5,
        f"generator_loss(logits −1) should be −log σ(−1) = {sp(1.0):.4f} (the "
        f"non-saturating default), got {ns_val:.4f}",
    )
    expect(
        abs(sat_val + sp(-1.0)) < 1e-5,
        f"generator_loss(logits −1, saturating=True) should be log(1 − σ(−1)) = {-sp(-1.0):.4f}, got {sat_val:.4f}",
    )


@public_check("q2_gan_losses")
def losses_are_stable(ns):
    """finite values and gradients at logits of ±100"""
    import torch

    big = torch.tensor([100.0, -100.0], requires_grad=True)
    # d/dℓ softplus(±ℓ) = σ(±ℓ): about 1 where D is confidently wrong, so the gradient must not vanish there
    for name, f, want in (
        ("discriminator_loss(ℓ, ℓ)", lambda t: ns["discriminator_loss"](t, t), [0.5, -0.5]),
        ("generator_loss", lambda t: ns["generator_loss"](t), [0.0, -0.5]),
        ("generator_loss(saturating=True)", lambda t: ns["generator_loss"](t, saturating=True), [-0.5, 0.0]),
    ):
        value = f(big)
        expect(isinstance(value, torch.Tensor) and value.dim() == 0, f"{name} returns a 0-dim tensor")
        (grad,) = torch.autograd.grad(value, big)
        expect(
            bool(torch.isfinite(value)) and bool(torch.isfinite(grad).all()),
            f"{name} at logits ±100 gives {float(value.detach())} (gradient {grad.tolist()}): compute it from the "
            "logits with "
            "softplus or F.binary_cross_entropy_with_logits, never log(sigmoid(·))",
        )
        expect(
            torch.allclose(grad, torch.tensor(want), atol=1e-4),
            f"{name}: the gradient w.r.t. the logits [100, −100] is {grad.tolist()}, expected {want} — a sigmoid "
            "followed by a log (or a clamped BCE on probabilities) loses the gradient where D is confidently wrong",
        )


@public_check("q3_optimizers")
def one_adam_per_player(ns):
    """Adam over each network's own parameters, with the config's lr and betas"""
    import torch

    from labkit.gan import GANConfig

    G, D = torch.nn.Linear(2, 3), torch.nn.Linear(3, 1)
    cfg = GANConfig(lr_g=3e-3, lr_d=7e-4, betas=(0.3, 0.95))
    opt_g, opt_d = ns["make_optimizers"](G, D, cfg)
    for name, opt, net, lr in (("opt_g", opt_g, G, 3e-3), ("opt_d", opt_d, D, 7e-4)):
        expect(isinstance(opt, torch.optim.Adam), f"{name} should be a torch.optim.Adam")
        held = {id(p) for grp in opt.param_groups for p in grp["params"]}
        expect(held == {id(p) for p in net.parameters()}, f"{name} must hold exactly its own network's parameters")
        expect(
            all(abs(grp["lr"] - lr) < 1e-12 and tuple(grp["betas"]) == (0.3, 0.95) for grp in opt.param_groups),
            f"{name}: lr should be {lr:g} and betas (0.3, 0.95), from cfg",
        )


class _Spy:
    """An optimiser that logs each step into a list shared by both players: who stepped, copies of its own
    gradients, the other network's parameters and summed |gradient| then, and a copy of its own network after."""

    def __init__(self, opt, who, own, other, log):
        self.opt, self.who, self.own, self.other, self.log = opt, who, own, other, log

    def zero_grad(self, set_to_none=True):
        self.opt.zero_grad(set_to_none=set_to_none)

    def step(self, closure=None):
        import copy

        import torch

        entry = {
            "who": self.who,
            "grads": [torch.zeros_like(p) if p.grad is None else p.grad.clone() for p in self.own.parameters()],
            "other": [p.detach().clone() for p in self.other.parameters()],
            "other_grad": _grad_sum(self.other),
        }
        out = self.opt.step()
        entry["after"] = copy.deepcopy(self.own)
        self.log.append(entry)
        return out

    def __getattr__(self, name):
        return getattr(self.__dict__["opt"], name)


def _grad_sum(net):
    return sum(float(p.grad.double().abs().sum()) for p in net.parameters() if p.grad is not None)


def _same(xs, ys, atol=0.0):
    import torch

    return all(torch.allclose(x, y, rtol=0, atol=atol) if atol else torch.equal(x, y) for x, y in zip(xs, ys))


@public_check("q4_gan_step")
def step_follows_the_card(ns):
    """two calls (the second saturating): D steps first on its own loss's gradient, leaving G alone; then G through the updated D, leaving D alone; the returned numbers"""  # noqa: E501 — the first docstring line is the check's title (labkit.selfcheck)
    import copy

    import torch

    torch.manual_seed(0)
    G = torch.nn.Sequential(torch.nn.Linear(3, 16), torch.nn.Tanh(), torch.nn.Linear(16, 64), torch.nn.Tanh())
    D = torch.nn.Sequential(torch.nn.Linear(64, 16), torch.nn.Tanh(), torch.nn.Linear(16, 1), torch.nn.Flatten(0))
    log = []
    opt_g = _Spy(torch.optim.SGD(G.parameters(), lr=0.1), "G", G, D, log)
    opt_d = _Spy(torch.optim.SGD(D.parameters(), lr=0.1), "D", D, G, log)
    gen = torch.Generator().manual_seed(1)
    d_loss, g_loss = ns["discriminator_loss"], ns["generator_loss"]  # your own losses: judged in exercise 2
    for call, saturating in ((1, False), (2, True)):
        real, z = torch.rand(8, 64, generator=gen) * 2 - 1, torch.randn(8, 3, generator=gen)
        g0, d0, left = copy.deepcopy(G), copy.deepcopy(D), _grad_sum(G)
        del log[:]
        out = ns["gan_step"](G, D, opt_g, opt_d, real, z, saturating=saturating)
        at = f"call {call} (saturating={saturating})"
        who = [e["who"] for e in log]
        expect(
            who == ["D", "G"],
            f"{at}: the optimisers stepped in the order {who}; expected one step of opt_d, then one of opt_g",
        )
        at_d, at_g = log
        expect(
            _same(at_d["other"], g0.parameters()) and at_d["other_grad"] in (0.0, left),
            f"{at}: when opt_d stepped, G's .grad (or G itself) had changed since the call began — D's loss reached "
            "G: give D the generated images detached from G's graph",
        )
        want = torch.autograd.grad(d_loss(d0(real), d0(g0(z).detach())), list(d0.parameters()))
        expect(
            _same(at_d["grads"], want, atol=1e-5),
            f"{at}: the gradient opt_d stepped on is not that of discriminator_loss(D(real), D(G(z))) in this call "
            "— zero D's gradients before its backward (G's backward also writes into D's .grad)",
        )
        expect(
            _same(at_g["other"], at_d["after"].parameters()),
            f"{at}: D changed between its own step and G's step: G's step must not update D",
        )
        d1 = at_d["after"]
        want = torch.autograd.grad(g_loss(d1(g0(z)), saturating=saturating), list(g0.parameters()))
        expect(
            _same(at_g["grads"], want, atol=1e-5),
            f"{at}: the gradient opt_g stepped on is not that of generator_loss(D(G(z)), saturating={saturating}) "
            "through the UPDATED D, with the z given, in this call only",
        )
        expect(
            isinstance(out, dict) and all(type(out.get(k)) is float for k in ("d_loss", "g_loss", "d_real", "d_fake")),
            "return a dict of Python floats with keys d_loss, g_loss, d_real, d_fake",
        )
        with torch.no_grad():
            d_real, d_fake = torch.sigmoid(d0(real)).mean(), torch.sigmoid(d0(g0(z))).mean()
            want_d, want_g = d_loss(d0(real), d0(g0(z))), g_loss(d1(g0(z)), saturating=saturating)
        got = [out[k] for k in ("d_loss", "g_loss", "d_real", "d_fake")]
        expect(
            all(abs(g - float(w)) < 1e-5 for g, w in zip(got, (want_d, want_g, d_real, d_fake))),
            f"{at}: you returned d_loss, g_loss, d_real, d_fake = {[round(g, 5) for g in got]}, expected "
            f"{[round(float(w), 5) for w in (want_d, want_g, d_real, d_fake)]} (d_real and d_fake as D saw the "
            "batch in its step, before its update)",
        )


@public_check("q5_sample_grid")
def grid_of_the_samples(ns):
    """images are to_pixels(G(z)); block (r, c) holds sample r·cols + c; both float32 numpy arrays"""
    import numpy as np
    import torch

    from labkit.gan import to_pixels

    torch.manual_seed(0)
    G = torch.nn.Sequential(torch.nn.Linear(2, 64), torch.nn.Tanh())
    before = [p.detach().clone() for p in G.parameters()]
    z = torch.randn(6, 2, generator=torch.Generator().manual_seed(4))
    images, grid = ns["sample_grid"](G, z, 2, 3)
    with torch.no_grad():
        want = to_pixels(G(z))
    expect(
        all(isinstance(x, np.ndarray) and x.dtype == np.float32 for x in (images, grid)),
        f"images and grid should be float32 numpy arrays, got {type(images).__name__} "
        f"{getattr(images, 'dtype', '')} and {type(grid).__name__} {getattr(grid, 'dtype', '')}",
    )
    images, grid = np.asarray(images), np.asarray(grid)
    expect(
        images.shape == (6, 8, 8) and grid.shape == (16, 24),
        f"2 rows × 3 cols: images (6, 8, 8) and grid (16, 24); got {images.shape} and {grid.shape}",
    )
    expect(np.allclose(images, want, atol=1e-4), "images should be to_pixels(G(z)) of the z given, in its order")
    expect(
        all(
            np.allclose(grid[r * 8 : (r + 1) * 8, c * 8 : (c + 1) * 8], images[r * 3 + c])
            for r in range(2)
            for c in range(3)
        ),
        "block (r, c) of the grid should hold sample r·cols + c (fill rows of blocks left to right)",
    )
    expect(all(torch.equal(a, b) for a, b in zip(before, G.parameters())), "sampling must not change G")


@public_check("q6_sample_quality")
def frechet_of_known_clouds(ns):
    """d_F: 0 for a set against itself, ‖shift‖² for a shifted copy, tr Σ + ‖μ‖² against 2·f; a collapsed set"""
    import numpy as np

    f = np.random.default_rng(0).normal(size=(40, 3)) + [1.0, 0.0, -2.0]
    fd = ns["frechet_distance"]
    same, shifted, scaled = fd(f, f), fd(f, f + [3.0, 0.0, 4.0]), fd(f, 2 * f)
    expect(isinstance(same, float), "return a Python float")
    expect(abs(same) < 1e-6, f"a feature set against itself should give 0, got {same:.3g}")
    expect(
        abs(shifted - 25.0) < 1e-6,
        f"a copy shifted by (3, 0, 4) should give ‖shift‖² = 25 (same covariance), got {shifted:.6g}",
    )
    want = np.trace(np.cov(f, rowvar=False)) + float((f.mean(0) ** 2).sum())
    expect(
        abs(scaled - want) < 1e-6 * want,
        f"f against 2·f should give tr Σ + ‖μ‖² = {want:.6g} (Σ with np.cov: N − 1), got {scaled:.6g}",
    )
    few = np.repeat(np.random.default_rng(0).normal(size=(2, 6)), 20, axis=0)  # collapsed: a singular covariance
    g = np.random.default_rng(1).normal(size=(40, 6))
    with np.errstate(all="ignore"):
        moved, there, back = fd(few, few + [3.0, 0, 4.0, 0, 0, 0]), fd(few, g), fd(g, few)
    expect(
        abs(moved - 25.0) < 1e-5 and np.isfinite(there) and abs(there - back) < 1e-6 * (1 + abs(there)),
        f"a collapsed set (2 points repeated in 6 dimensions: a singular covariance): against its copy shifted by "
        f"(3, 0, 4, 0, 0, 0) you gave {moved:.6g} (expected 25), against other points {there:.6g} and {back:.6g} "
        "the other way round — round-off makes zero eigenvalues slightly negative: clip them to 0",
    )


@public_check("q6_sample_quality")
def coverage_of_real_digits(ns):
    """shares and coverage of 94 zeros, 5 ones and 1 two (a share of exactly min_share counts, 0.01 does not)"""
    import numpy as np

    from labkit import gan

    images, labels = gan.digits()
    clf = gan.trusted_classifier()
    right = clf.predict(images) == labels
    pick = np.concatenate([np.flatnonzero(right & (labels == d))[:n] for d, n in ((0, 94), (1, 5), (2, 1))])
    q = ns["sample_quality"](images[pick], clf.features(images[:500]), clf)
    shares = np.asarray(q["shares"], dtype=float)
    expect(
        isinstance(q["shares"], np.ndarray) and q["shares"].dtype == np.float64,
        f"shares should be a float64 numpy array, got {type(q['shares']).__name__}",
    )
    expect(
        shares.shape == (10,) and abs(shares.sum() - 1) < 1e-9,
        f"shares: 10 numbers (every class, absent ones too) that sum to 1; got shape {shares.shape}",
    )
    expect(type(q["coverage"]) is int, f"coverage should be a Python int, got {type(q['coverage']).__name__}")
    expect(
        np.allclose(shares[:3], [0.94, 0.05, 0.01]),
        f"94 zeros, 5 ones, 1 two: shares should start 0.94, 0.05, 0.01, got {shares[:3]}",
    )
    expect(
        q["coverage"] == 2,
        f"coverage should be 2: a share of exactly min_share = 0.05 counts, a share of 0.01 does "
        f"not; got {q['coverage']}",
    )
    strict = ns["sample_quality"](images[pick], clf.features(images[:500]), clf, min_share=0.5)["coverage"]
    expect(strict == 1, f"with min_share=0.5 the coverage should be 1 (only the zeros' 0.94), got {strict}")
    want = ns["frechet_distance"](clf.features(images[pick]), clf.features(images[:500]))
    expect(
        abs(q["fid"] - want) < 1e-6 * (1 + want),
        "fid should be frechet_distance of the classifier's features of the images against real_features",
    )
