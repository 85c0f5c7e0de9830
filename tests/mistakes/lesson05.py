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
        "d_squeeze_all",
        {"q1_networks": [("return self.net(x).squeeze(-1)", "return self.net(x).squeeze()")]},
        case=("B = 1",),
        why="squeeze() drops the batch dimension too: a 0-dim tensor for a batch of one image",
    ),
    Mistake(
        "g_layers_created_out_of_order",
        {
            "q1_networks": [
                (
                    _G_NET,
                    "self.out = nn.Linear(hidden, 64)\n        self.fc1, self.fc2 = nn.Linear(z_dim, hidden), "
                    "nn.Linear(hidden, hidden)",
                ),
                (
                    "    def forward(self, z):\n        ### BEGIN SOLUTION\n        return self.net(z)",
                    "    def forward(self, z):\n        ### BEGIN SOLUTION\n"
                    "        return torch.tanh(self.out(F.leaky_relu(self.fc2(F.leaky_relu(self.fc1(z), 0.2)), 0.2)))",
                ),
            ]
        },
        case=("parameters() order",),
        why="the output layer created first: parameters() lists it first, so weights set by order land elsewhere",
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
        "saturating_sign_flipped",
        {
            "q2_gan_losses": [
                ("        return -F.softplus(fake_logits).mean()", "        return F.softplus(fake_logits).mean()")
            ]
        },
        case=("saturating",),
        why="the saturating loss without its minus: log(1 − σ) is −softplus",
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
    Mistake(
        "learning_rates_swapped",
        {
            "q3_optimizers": [
                (
                    _OPTS,
                    _OPTS.replace("lr=cfg.lr_g", "lr=LR_D")
                    .replace("lr=cfg.lr_d", "lr=cfg.lr_g")
                    .replace("LR_D", "cfg.lr_d"),
                )
            ]
        },
        case=("lr",),
        why="G's optimiser gets D's learning rate and D's gets G's",
    ),
    Mistake(
        "sgd_not_adam",
        {
            "q3_optimizers": [
                (_OPTS, _OPTS.replace("torch.optim.Adam", "torch.optim.SGD").replace(", betas=tuple(cfg.betas)", ""))
            ]
        },
        case=("Adam",),
        why="plain SGD where the card asks for Adam",
    ),
    Mistake(
        "optimizers_over_parameter_lists",
        {
            "q3_optimizers": [
                (
                    _OPTS,
                    "opt_g = torch.optim.Adam([{'params': list(G.parameters())}], lr=cfg.lr_g, betas=cfg.betas)\n"
                    "    opt_d = torch.optim.Adam(params=[p for p in D.parameters()], betas=cfg.betas, lr=cfg.lr_d)\n"
                    "    return opt_g, opt_d",
                )
            ]
        },
        public=False,
        expect=FULL,
        why="correct: a parameter group and a list of parameters, keywords in another order",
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
        case=("G's .grad",),
        why="retain_graph hides the error: G steps on ∇L_G + ∇L_D",
    ),
    Mistake(
        "g_step_updates_d",
        {"q4_gan_step": [(_G_STEP, _G_STEP + "    opt_d.step()\n")]},
        case=("opt_d",),
        why="D is stepped again on G's loss gradients",
    ),
    Mistake(
        "g_steps_first",
        {
            "q4_gan_step": [
                (_D_STEP + "    opt_d.step()\n\n" + _G_STEP, _G_STEP + "\n" + _D_STEP + "    opt_d.step()\n")
            ]
        },
        case=("order",),
        why="G's step before D's: Algorithm 1 updates D first and G through the updated D",
    ),
    Mistake(
        "d_never_zeroed",
        {"q4_gan_step": [("    opt_d.zero_grad()\n", "")]},
        case=("opt_d's step",),
        why="D's gradients accumulate, including those G's loss left in D",
    ),
    Mistake(
        "d_loss_arguments_swapped",
        {
            "q4_gan_step": [
                ("discriminator_loss(real_logits, fake_logits)", "discriminator_loss(fake_logits, real_logits)")
            ]
        },
        case=("D's steps",),
        why="D trained to call the generated images real and the real ones generated",
    ),
    Mistake(
        "saturating_not_passed",
        {"q4_gan_step": [("loss_g = generator_loss(D(fake), saturating)", "loss_g = generator_loss(D(fake))")]},
        case=("saturating = True",),
        why="the saturating argument is ignored",
    ),
    Mistake(
        "g_step_on_fresh_noise",
        {
            "q4_gan_step": [
                (
                    "loss_g = generator_loss(D(fake), saturating)",
                    "loss_g = generator_loss(D(G(torch.randn_like(z))), saturating)",
                )
            ]
        },
        case=("generator",),
        why="G's step on latent vectors it draws itself, not the z given",
    ),
    Mistake(
        "stats_after_update",
        {
            "q4_gan_step": [
                ('"d_real": torch.sigmoid(real_logits).mean().item()', '"d_real": torch.sigmoid(D(real)).mean().item()')
            ]
        },
        case=("d_real",),
        why="D(x) reported after D's update, not from D's step",
    ),
    Mistake(
        "losses_returned_as_tensors",
        {
            "q4_gan_step": [
                (
                    '{"d_loss": loss_d.item(), "g_loss": loss_g.item(),',
                    '{"d_loss": loss_d.detach(), "g_loss": loss_g.detach(),',
                )
            ]
        },
        case=("Python floats",),
        why="0-dim tensors returned where the card asks for Python floats",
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
    Mistake(
        "modules_zeroed_one_pass_through_d",
        {
            "q4_gan_step": [
                (
                    _D_STEP,
                    "    D.zero_grad()\n    both = D(torch.cat([real, fake.detach()]))\n"
                    "    real_logits, fake_logits = both[: len(real)], both[len(real) :]\n"
                    "    loss_d = discriminator_loss(real_logits, fake_logits)\n    loss_d.backward()\n",
                ),
                (_G_STEP, _G_STEP.replace("    opt_g.zero_grad()\n", "    G.zero_grad(set_to_none=False)\n")),
            ]
        },
        public=False,
        expect=FULL,
        why="correct: gradients cleared through the modules, D run once on real and generated images together",
    ),
    Mistake(
        "no_grad_images_for_d",
        {
            "q4_gan_step": [
                ("    fake = G(z)\n", "    with torch.no_grad():\n        fake = G(z)\n"),
                ("loss_g = generator_loss(D(fake), saturating)", "loss_g = generator_loss(D(G(z)), saturating)"),
            ]
        },
        public=False,
        expect=FULL,
        why="correct: D's images made without a graph, G's own pass for its step",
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
                    "images = to_pixels(G(z))",
                    "images = G(z).numpy().reshape(-1, 8, 8)",
                )
            ]
        },
        case=("pixels",),
        why="G's [-1, 1] output not mapped to pixels [0, 16]",
    ),
    Mistake(
        "grid_filled_in_a_float64_array",
        {
            "q5_sample_grid": [
                (
                    _GRID,
                    "grid = np.zeros((rows * 8, cols * 8))\n    for k in range(rows * cols):\n"
                    "        r, c = divmod(k, cols)\n"
                    "        grid[r * 8 : (r + 1) * 8, c * 8 : (c + 1) * 8] = images[k]",
                ),
                ("return images, grid.astype(np.float32)", "return images, grid"),
            ]
        },
        case=("float32",),
        why="np.zeros makes float64: the grid is returned in the wrong dtype",
    ),
    Mistake(
        "grid_by_concatenation",
        {
            "q5_sample_grid": [
                (
                    _GRID,
                    "grid = np.concatenate([np.concatenate(list(images[r * cols : (r + 1) * cols]), axis=1) "
                    "for r in range(rows)])",
                ),
            ]
        },
        public=False,
        expect=FULL,
        why="correct: each block-row concatenated left to right, the rows stacked",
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
        "eigenvalues_not_clipped",
        {
            "q6_sample_quality": [
                ("root1 = (v * np.sqrt(np.clip(w, 0, None))) @ v.T", "root1 = (v * np.sqrt(w)) @ v.T"),
                ("cross = np.sqrt(np.clip(lam, 0, None)).sum()", "cross = np.sqrt(lam).sum()"),
            ]
        },
        why="round-off below 0 on a singular covariance: sqrt gives NaN (or eigvalsh fails)",
    ),
    Mistake(
        "shares_without_minlength",
        {
            "q6_sample_quality": [
                ("np.bincount(classifier.predict(images), minlength=10)", "np.bincount(classifier.predict(images))")
            ]
        },
        case=("shares",),
        why="classes above the largest predicted one get no share: fewer than 10 numbers",
    ),
    Mistake(
        "coverage_threshold_hard_coded",
        {"q6_sample_quality": [("int((shares >= min_share).sum())", "int((shares >= 0.05).sum())")]},
        case=("min_share = 0.4",),
        why="the card's default 0.05 used whatever min_share is passed",
    ),
    Mistake(
        "fid_on_pixels",
        {
            "q6_sample_quality": [
                (
                    "fid = frechet_distance(classifier.features(images), real_features)",
                    "fid = frechet_distance(np.reshape(images, (len(images), -1)), real_features)",
                )
            ]
        },
        why="the distance between raw pixels and the real features, not between two feature sets",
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
