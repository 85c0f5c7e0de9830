"""Classic word2vec mistakes, as small edits of lesson 06's solution cells (see mistakes/spec.py)."""

from mistakes.spec import Mistake

LESSON = "06_word2vec"
SORT = "key=lambda w: (-counts[w], w))"
KEEP = "    keep = np.minimum(1.0, np.sqrt(t / freq))"
RANGE = "range(max(0, i - window), min(len(s), i + window + 1))"
POW = "dtype=torch.float64) ** power"
NOISE = '    noise = F.logsigmoid(-torch.einsum("bkd,bd->bk", negatives, centre)).sum(-1)'
NEG = "            negatives = sampler.sample(len(batch), cfg.negatives)"
UNIT = "    unit = E / E.norm(dim=1, keepdim=True).clamp_min(1e-12)"
MISTAKES = [
    Mistake(
        "vocab_ties_first_seen",
        {"q1_build_vocab": [(SORT, "key=lambda w: -counts[w])")]},
        case=("min_count", "words"),
        why="ties keep the order of first appearance, not alphabetical",
    ),
    Mistake(
        "vocab_min_count_strict",
        {"q1_build_vocab": [("if c >= min_count", "if c > min_count")]},
        case=("min_count",),
        why="drops words seen exactly min_count times",
    ),
    Mistake(
        "subsample_inverted",
        {"q2_subsample": [(KEEP, "    keep = 1.0 - np.minimum(1.0, np.sqrt(t / freq))")]},
        case=("p_keep",),
        why="keeps a word with the discard probability",
    ),
    Mistake(
        "subsample_global_rng",
        {"q2_subsample": [("u = rng.random(len(s))", "u = np.random.random(len(s))")]},
        case=("p_keep",),
        public=False,  # the public check's repeat-with-the-same-seed test did not flag it
        why="draws from numpy's global generator instead of the rng given",
    ),
    Mistake(
        "subsample_counts_not_frequencies",
        {"q2_subsample": [("freq = counts / counts.sum()", "freq = counts")]},
        case=("p_keep",),
        why="uses raw counts as f(w): every word is thinned to almost nothing",
    ),
    Mistake(
        "window_off_by_one",
        {"q3_context_pairs": [(RANGE, RANGE.replace("i + window + 1", "i + window"))]},
        case=("window",),
        why="the right half of the window stops one short",
    ),
    Mistake(
        "centre_its_own_context",
        {
            "q3_context_pairs": [
                (
                    "                if j != i:\n                    pairs",
                    "                if True:\n                    pairs",
                )
            ]
        },
        case=("window", "extra"),
        why="pairs every centre with itself",
    ),
    Mistake(
        "pairs_cross_sentences",
        {
            "q3_context_pairs": [
                (
                    "    pairs = []\n    for s in sentences:",
                    "    pairs = []\n    for s in [[w for s in sentences for w in s]]:",
                )
            ]
        },
        case=("window",),
        why="concatenates the sentences: windows cross sentence boundaries",
    ),
    Mistake(
        "negatives_uniform",
        {"q4_negative_sampler": [(POW, "dtype=torch.float64) ** 0")]},
        case=("probs",),
        why="draws noise words uniformly",
    ),
    Mistake(
        "negatives_unigram",
        {"q4_negative_sampler": [(POW, "dtype=torch.float64)")]},
        case=("probs",),
        why="forgets the ¾ power: noise from the raw unigram distribution",
    ),
    Mistake(
        "negatives_shape_k_by_n",
        {
            "q4_negative_sampler": [
                (
                    "return torch.multinomial(self.probs, n * k, replacement=True, "
                    "generator=self.generator).reshape(n, k)",
                    "return torch.multinomial(self.probs, n * k, replacement=True, "
                    "generator=self.generator).reshape(k, n)",
                )
            ]
        },
        case=("shape",),
        why="the right draws in a (k, n) tensor (labkit mutants found it kept 1.69/2)",
    ),
    Mistake(
        "loss_mean_over_negatives",
        {"q5_sgns_loss": [(NOISE, NOISE.replace(".sum(-1)", ".mean(-1)"))]},
        case=("B =",),
        why="averages the K noise terms instead of summing them",
    ),
    Mistake(
        "loss_unstable_log_sigmoid",
        {
            "q5_sgns_loss": [
                (
                    "    positive = F.logsigmoid((centre * context).sum(-1))",
                    "    positive = torch.log(torch.sigmoid((centre * context).sum(-1)))",
                )
            ]
        },
        case=("1000",),
        why="log(sigmoid(x)) is -inf for very negative scores",
    ),
    Mistake(
        "loss_noise_sign",
        {"q5_sgns_loss": [(NOISE, NOISE.replace("F.logsigmoid(-torch", "F.logsigmoid(torch"))]},
        case=("B =",),
        why="rewards the noise words' scores instead of penalising them",
    ),
    Mistake(
        "train_never_zeroes",
        {"q6_train_sgns": [("            opt.zero_grad()\n", "")]},
        case=("sgd",),
        why="gradients accumulate over batches",
    ),
    Mistake(
        "train_uniform_negatives",
        {
            "q6_train_sgns": [
                (NEG, "            negatives = torch.randint(0, len(sampler.probs), (len(batch), cfg.negatives))")
            ]
        },
        case=("sampler",),
        why="ignores the sampler: draws noise words uniformly",
    ),
    Mistake(
        "train_losses_not_averaged",
        {"q6_train_sgns": [("losses.append(total / len(pairs))", "losses.append(total)")]},
        case=("mean loss per epoch",),
        public=False,
        why="returns each epoch's summed loss, not the mean per pair (labkit mutants found it kept 2.47/3)",
    ),
    Mistake(
        "train_ignores_optimizer",
        {"q6_train_sgns": [("    opt = optimizer or torch.optim.Adam", "    opt = torch.optim.Adam")]},
        case=("sgd",),
        why="always builds its own Adam",
    ),
    Mistake(
        "nearest_dot_product",
        {"q7_nearest": [(UNIT, "    unit = E")]},
        case=("cosine", "query"),
        why="ranks by the dot product",
    ),
    Mistake(
        "nearest_includes_itself",
        {"q7_nearest": [('    sims[torch.arange(len(queries)), queries] = -float("inf")\n', "")]},
        case=("query",),
        why="every word is its own nearest neighbour",
    ),
    Mistake(
        "analogy_returns_query",
        {"q8_analogy": [('    for q in (a, b, c):\n        sims[rows, q] = -float("inf")\n', "")]},
        case=("question",),
        why="does not exclude a, b and c",
    ),
    Mistake(
        "analogy_unnormalised",
        {"q8_analogy": [(UNIT, "    unit = E")]},
        case=("question",),
        why="adds the raw vectors (and ranks by dot product)",
    ),
    Mistake(
        "no_pairs_not_2d",
        {
            "q3_context_pairs": [
                ("return np.array(pairs, dtype=np.int64).reshape(-1, 2)", "return np.array(pairs, dtype=np.int64)")
            ]
        },
        expect={"q3_context_pairs": 1.82},
        why="no pair at all gives shape (0,), not the card's (0, 2): a "
        "minor check (0.5 of 5.5), always tested on [[4], []]",
    ),
    # correct, written differently: full marks
    Mistake(
        "pairs_bounds_by_test_ok",
        {
            "q3_context_pairs": [
                (RANGE, "range(i - window, i + window + 1)"),
                ("if j != i:", "if j != i and 0 <= j < len(s):"),
            ]
        },
        expect={"q3_context_pairs": 2},
        public=False,
        why="an equivalent rewrite of the window bounds",
    ),
    Mistake(
        "cosine_with_normalize_ok",
        {
            "q7_nearest": [(UNIT, "    unit = F.normalize(E, dim=1)")],
            "q8_analogy": [(UNIT, "    unit = F.normalize(E, dim=1)")],
        },
        expect={"q7_nearest": 2, "q8_analogy": 2},
        public=False,
        why="F.normalize instead of dividing by the clamped norm",
    ),
    # two independent mistakes in two exercises
    Mistake(
        "twice_window_and_power",
        {
            "q3_context_pairs": [(RANGE, RANGE.replace("i + window + 1", "i + window"))],
            "q4_negative_sampler": [(POW, "dtype=torch.float64) ** 0")],
        },
        case=(),
        why="window off by one and uniform noise",
    ),
]
