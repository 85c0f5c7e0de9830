"""Classic mistakes in lesson 05 (a GAN on digits), written from the solution's exercise cells; the
variants with ``expect`` at full points are correct but written differently (they must not be docked)."""

from mistakes.spec import Mistake

LESSON = "05_gan"

_LD = "return F.softplus(-real_logits).mean() + F.softplus(fake_logits).mean()"
_NS = "return F.softplus(-fake_logits).mean()"
_OPTS = (
    "opt_g = torch.optim.Adam(G.parameters(), lr=cfg.lr_g, betas=tuple(cfg.betas))\n"
    "    opt_d = torch.optim.Adam(D.parameters(), lr=cfg.lr_d, betas=tuple(cfg.betas))\n    return opt_g, opt_d"
)
_D_STEP = (
    "    opt_d.zero_grad()\n    real_logits, fake_logits = D(real), D(fake.detach())\n"
    "    loss_d = discriminator_loss(real_logits, fake_logits)\n    loss_d.backward()\n"
)
_G_STEP = (
    "    opt_g.zero_grad()\n    loss_g = generator_loss(D(fake), saturating)\n    loss_g.backward()\n    opt_g.step()\n"
)
_Z = "z = torch.randn(len(real), z_dim, generator=generator)\n    fake = G(z)"
_GRID = "grid = images.reshape(rows, cols, 8, 8).transpose(0, 2, 1, 3).reshape(rows * 8, cols * 8)"
_COV = "s1, s2 = np.cov(f1, rowvar=False), np.cov(f2, rowvar=False)"
_ROOT = (
    "    w, v = np.linalg.eigh(s1)\n    root1 = (v * np.sqrt(np.clip(w, 0, None))) @ v.T\n"
    "    lam = np.linalg.eigvalsh(root1 @ s2 @ root1)\n    cross = np.sqrt(np.clip(lam, 0, None)).sum()\n"
)
_G_NET = (
    "self.net = nn.Sequential(nn.Linear(z_dim, hidden), nn.LeakyReLU(0.2), nn.Linear(hidden, hidden),\n"
    "                                 nn.LeakyReLU(0.2), nn.Linear(hidden, 64), nn.Tanh())"
)
FULL = {
    "q1_networks": 2.0,
    "q2_gan_losses": 2.0,
    "q3_optimizers": 1.0,
    "q4_gan_step": 3.0,
    "q5_sample_grid": 1.0,
    "q6_sample_quality": 2.0,
}

MISTAKES = [
    # q1: the networks
    Mistake(
        "d_ends_with_sigmoid",
        {
            "q1_networks": [
                ("nn.LeakyReLU(0.2), nn.Linear(hidden, 1))", "nn.LeakyReLU(0.2), nn.Linear(hidden, 1), nn.Sigmoid())")
            ]
        },
        case=("discriminator",),
        why="D outputs probabilities: with the logit losses the sigmoid is applied twice",
    ),
    Mistake(
        "g_without_tanh",
        {"q1_networks": [("nn.Linear(hidden, 64), nn.Tanh())", "nn.Linear(hidden, 64))")]},
        case=("generator",),
        why="G's images are not squashed into [-1, 1]",
    ),
    Mistake(
        "g_relu_not_leaky",
        {"q1_networks": [("nn.Linear(z_dim, hidden), nn.LeakyReLU(0.2),", "nn.Linear(z_dim, hidden), nn.ReLU(),")]},
        case=("generator",),
        why="ReLU where the card says LeakyReLU(0.2)",
    ),
    Mistake(
        "d_keeps_last_dim",
        {"q1_networks": [("return self.net(x).squeeze(-1)", "return self.net(x)")]},
        case=("discriminator",),
        why="logits of shape (B, 1), not (B,)",
    ),
    Mistake(
        "networks_as_attributes",
        {
            "q1_networks": [
                (
                    _G_NET,
                    "self.fc1, self.fc2, self.fc3 = nn.Linear(z_dim, hidden), nn.Linear(hidden, hidden), "
                    "nn.Linear(hidden, 64)",
                ),
                (
                    "    def forward(self, z):\n        ### BEGIN SOLUTION\n        return self.net(z)",
                    "    def forward(self, z):\n        ### BEGIN SOLUTION\n"
                    "        return torch.tanh(self.fc3(F.leaky_relu(self.fc2(F.leaky_relu(self.fc1(z), 0.2)), 0.2)))",
                ),
            ]
        },
        public=False,
        expect=FULL,
        why="correct: separate layers and functional activations",
    ),
    # q2: the losses
    Mistake(
        "labels_swapped",
        {"q2_gan_losses": [(_LD, "return F.softplus(real_logits).mean() + F.softplus(-fake_logits).mean()")]},
        case=("L_D",),
        why="real images labelled 0, generated 1",
    ),
    Mistake(
        "saturating_by_default",
        {"q2_gan_losses": [("    if saturating:\n", "    if not saturating:\n")]},
        case=("non-saturating",),
        why="G trained on log(1 - D(G(z))) by default",
    ),
    Mistake(
        "sigmoid_twice",
        {
            "q2_gan_losses": [
                (
                    _LD,
                    "return (F.binary_cross_entropy_with_logits(torch.sigmoid(real_logits), "
                    "torch.ones_like(real_logits))\n            + F.binary_cross_entropy_with_logits("
                    "torch.sigmoid(fake_logits), torch.zeros_like(fake_logits)))",
                )
            ]
        },
        case=("L_D",),
        why="a sigmoid before a loss that takes logits",
    ),
    Mistake(
        "log_of_sigmoid",
        {"q2_gan_losses": [(_NS, "return -torch.log(torch.sigmoid(fake_logits)).mean()")]},
        case=("non-saturating",),
        why="unstable: log(sigmoid) overflows for confident logits",
    ),
    Mistake(
        "one_mean_of_all",
        {"q2_gan_losses": [(_LD, "return torch.cat([F.softplus(-real_logits), F.softplus(fake_logits)]).mean()")]},
        case=("L_D",),
        why="the mean of all m + n terms instead of the sum of two means",
    ),
    Mistake(
        "bce_on_probabilities",
        {
            "q2_gan_losses": [
                (
                    _LD,
                    "return (F.binary_cross_entropy(torch.sigmoid(real_logits), "
                    "torch.ones_like(real_logits))\n            + F.binary_cross_entropy("
                    "torch.sigmoid(fake_logits), torch.zeros_like(fake_logits)))",
                )
            ]
        },
        case=("gradient of L_D",),
        why="BCE on probabilities: torch clamps its log, the gradient vanishes at confident logits",
    ),
    Mistake(
        "losses_with_bce",
        {
            "q2_gan_losses": [
                (
                    _LD,
                    "return (F.binary_cross_entropy_with_logits(real_logits, torch.ones_like(real_logits))\n"
                    "            + F.binary_cross_entropy_with_logits(fake_logits, torch.zeros_like(fake_logits)))",
                ),
                (_NS, "return -F.logsigmoid(fake_logits).mean()"),
            ]
        },
        public=False,
        expect=FULL,
        why="correct: the library's BCE with logits and logsigmoid",
    ),
    # q3: the optimisers
    Mistake(
        "one_optimizer_for_both",
        {
            "q3_optimizers": [
                (
                    _OPTS,
                    "opt = torch.optim.Adam(list(G.parameters()) + list(D.parameters()), "
                    "lr=cfg.lr_g, betas=tuple(cfg.betas))\n    return opt, opt",
                )
            ]
        },
        case=("holds",),
        why="one Adam over both networks: D's step also moves G and G's step moves D",
    ),
    Mistake(
        "default_betas",
        {"q3_optimizers": [(_OPTS, _OPTS.replace(", betas=tuple(cfg.betas)", ""))]},
        case=("betas",),
        why="Adam's default betas, not the config's",
    ),
    # q4: the alternating step
    Mistake(
        "fake_not_detached",
        {"q4_gan_step": [("fake_logits = D(real), D(fake.detach())", "fake_logits = D(real), D(fake)")]},
        why="D's backward frees G's graph: G's backward then fails",
    ),
    Mistake(
        "not_detached_zeroed_once",
        {
            "q4_gan_step": [
                (
                    _D_STEP,
                    _D_STEP.replace("    opt_d.zero_grad()\n", "    opt_d.zero_grad()\n    opt_g.zero_grad()\n")
                    .replace("D(fake.detach())", "D(fake)")
                    .replace("loss_d.backward()", "loss_d.backward(retain_graph=True)"),
                ),
                (_G_STEP, _G_STEP.replace("    opt_g.zero_grad()\n", "")),
            ]
        },
        case=("fake detached",),
        why="retain_graph hides the error: G steps on ∇L_G + ∇L_D",
    ),
    Mistake(
        "g_step_updates_d",
        {"q4_gan_step": [(_G_STEP, _G_STEP + "    opt_d.step()\n")]},
        case=("opt_d",),
        why="D is stepped again on G's loss gradients",
    ),
    Mistake(
        "d_never_zeroed",
        {"q4_gan_step": [("    opt_d.zero_grad()\n", "")]},
        case=("opt_d",),
        why="D's gradients accumulate, including those G's loss left in D",
    ),
    Mistake(
        "saturating_not_passed",
        {"q4_gan_step": [("loss_g = generator_loss(D(fake), saturating)", "loss_g = generator_loss(D(fake))")]},
        case=("generator",),
        why="the saturating argument is ignored",
    ),
    Mistake(
        "z_from_global_rng",
        {"q4_gan_step": [(_Z, "z = torch.randn(len(real), z_dim)\n    fake = G(z)")]},
        why="z from torch's global generator, not the generator argument",
    ),
    Mistake(
        "stats_after_update",
        {
            "q4_gan_step": [
                ('"d_real": torch.sigmoid(real_logits).mean().item()', '"d_real": torch.sigmoid(D(real)).mean().item()')
            ]
        },
        case=("d_real",),
        public=False,
        why="D(x) reported after D's update, not from D's step",
    ),
    Mistake(
        "zero_both_at_top",
        {
            "q4_gan_step": [
                (_D_STEP, _D_STEP.replace("    opt_d.zero_grad()\n", "    opt_d.zero_grad()\n    opt_g.zero_grad()\n")),
                (_G_STEP, _G_STEP.replace("    opt_g.zero_grad()\n", "")),
            ]
        },
        public=False,
        expect=FULL,
        why="correct: both zeroed first (fake is detached, so G's gradient is its own)",
    ),
    Mistake(
        "fresh_fake_frozen_d",
        {
            "q4_gan_step": [
                (
                    _G_STEP,
                    "    opt_g.zero_grad()\n    D.requires_grad_(False)\n"
                    "    loss_g = generator_loss(D(G(z)), saturating)\n"
                    "    loss_g.backward()\n    D.requires_grad_(True)\n    opt_g.step()\n",
                )
            ]
        },
        public=False,
        expect=FULL,
        why="correct: G's loss on a recomputed G(z) through a frozen D",
    ),
    # q5: the grid
    Mistake(
        "grid_not_transposed",
        {"q5_sample_grid": [(_GRID, "grid = images.reshape(rows * 8, cols * 8)")]},
        case=("grid",),
        why="a plain reshape interleaves the images' rows",
    ),
    Mistake(
        "grid_rows_cols_swapped",
        {"q5_sample_grid": [(_GRID, _GRID.replace("reshape(rows, cols, 8, 8)", "reshape(cols, rows, 8, 8)"))]},
        case=("grid",),
        why="blocks filled column by column",
    ),
    Mistake(
        "grid_column_major",
        {
            "q5_sample_grid": [
                (_GRID, "grid = images.reshape(cols, rows, 8, 8).transpose(1, 2, 0, 3).reshape(rows * 8, cols * 8)")
            ]
        },
        case=("grid",),
        why="sample r + c·rows in block (r, c): the grid filled column by column (the same as "
        "the right one when rows = 1, so the grader always draws at least two rows)",
    ),
    Mistake(
        "no_pixel_scale",
        {
            "q5_sample_grid": [
                (
                    "images = to_pixels(G(torch.randn(rows * cols, z_dim, generator=generator)))",
                    "images = G(torch.randn(rows * cols, z_dim, generator=generator)).numpy().reshape(-1, 8, 8)",
                )
            ]
        },
        case=("pixels",),
        why="G's [-1, 1] output not mapped to pixels [0, 16]",
    ),
    # q6: quality and diversity
    Mistake(
        "biased_covariance",
        {
            "q6_sample_quality": [
                (_COV, "s1, s2 = np.cov(f1, rowvar=False, bias=True), np.cov(f2, rowvar=False, bias=True)")
            ]
        },
        case=("Fréchet",),
        why="covariance divided by N, not N - 1",
    ),
    Mistake(
        "no_root_of_cross_term",
        {
            "q6_sample_quality": [
                ("cross = np.sqrt(np.clip(lam, 0, None)).sum()", "cross = np.clip(lam, 0, None).sum()")
            ]
        },
        case=("Fréchet",),
        why="tr(Σ1 Σ2) instead of tr (Σ1 Σ2)^(1/2)",
    ),
    Mistake(
        "coverage_strict",
        {"q6_sample_quality": [("(shares >= min_share)", "(shares > min_share)")]},
        case=("coverage",),
        why="a share of exactly min_share is not counted",
    ),
    Mistake(
        "coverage_any_sample",
        {"q6_sample_quality": [("int((shares >= min_share).sum())", "int((shares > 0).sum())")]},
        case=("coverage",),
        why="counts every digit that appears once",
    ),
    Mistake(
        "frechet_with_sqrtm",
        {
            "q6_sample_quality": [
                (_ROOT, "    from scipy import linalg\n    cross = np.trace(linalg.sqrtm(s1 @ s2)).real\n")
            ]
        },
        public=False,
        expect=FULL,
        why="correct: scipy's sqrtm of the product, real part",
    ),
    # two independent mistakes: no cascade into gan_step (it runs with the reference losses)
    Mistake(
        "labels_swapped_and_g_step_updates_d",
        {
            "q2_gan_losses": [(_LD, "return F.softplus(real_logits).mean() + F.softplus(-fake_logits).mean()")],
            "q4_gan_step": [(_G_STEP, _G_STEP + "    opt_d.step()\n")],
        },
    ),
]
