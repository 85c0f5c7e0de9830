"""Classic word2vec mistakes, as small edits of lesson 06's solution cells (see mistakes/spec.py): at least one per
card rule, and correct rewrites for the freedoms the cards leave."""

from mistakes.spec import Mistake

LESSON = "06_word2vec"
SORT = "key=lambda w: (-counts[w], w))"
KEEP = "    keep = np.minimum(1.0, np.sqrt(t / freq))"
RANGE = "range(max(0, i - window), min(len(s), i + window + 1))"
POW = "dtype=torch.float64) ** power"
DRAW = "return torch.multinomial(self.probs, n * k, replacement=True, generator=self.generator).reshape(n, k)"
NOISE = '    noise = F.logsigmoid(-torch.einsum("bkd,bd->bk", negatives, centre)).sum(-1)'
NEGS = '    neg = torch.sigmoid(torch.einsum("bkd,bd->bk", negatives, centre)).unsqueeze(-1)'
GCEN = "    g_centre = (pos - 1) * context + (neg * negatives).sum(1)"
NEG = "            negatives = sampler.sample(len(batch), cfg.negatives)"
STEP = "            loss = sgns_loss(model.centre(batch[:, 0]), model.context(batch[:, 1]), model.context(negatives))"
UNIT = "    unit = E / E.norm(dim=1, keepdim=True).clamp_min(1e-12)"
FULL = {
    "q1_build_vocab": 2,
    "q2_subsample": 2,
    "q3_context_pairs": 2,
    "q4_negative_sampler": 2,
    "q5_sgns_loss": 3,
    "q6_sgns_gradient": 2,
    "q7_train_sgns": 3,
    "q8_nearest": 2,
    "q9_analogy": 2,
}


def ok(*exercises):
    return {ex: FULL[ex] for ex in exercises}


MISTAKES = [
    # q1 build_vocab
    Mistake(
        "vocab_ties_first_seen",
        {"q1_build_vocab": [(SORT, "key=lambda w: -counts[w])")]},
        case=("words",),
        why="ties keep the order of first appearance, not alphabetical (rule order)",
    ),
    Mistake(
        "vocab_min_count_strict",
        {"q1_build_vocab": [("if c >= min_count", "if c > min_count")]},
        case=("min_count",),
        why="drops words seen exactly min_count times (rule min_count)",
    ),
    Mistake(
        "vocab_counts_dtype_dropped",
        {
            "q1_build_vocab": [
                ("np.array([counts[w] for w in kept], dtype=np.int64)", "np.array([counts[w] for w in kept])")
            ]
        },
        case=("empty", "int64"),
        why="no dtype=: numpy infers int64 from the counts, but float64 for an empty corpus (rule empty)",
    ),
    Mistake(
        "vocab_counts_once_per_sentence",
        {
            "q1_build_vocab": [
                ("Counter(w for s in sentences for w in s)", "Counter(w for s in sentences for w in set(s))")
            ]
        },
        case=("counts",),
        why="counts sentences containing a word, not its occurrences (rule counts)",
    ),
    # q2 subsample
    Mistake(
        "subsample_inverted",
        {"q2_subsample": [(KEEP, "    keep = 1.0 - np.minimum(1.0, np.sqrt(t / freq))")]},
        case=("p_keep",),
        why="keeps a word with the discard probability (rule p_keep)",
    ),
    Mistake(
        "subsample_global_rng",
        {"q2_subsample": [("u = rng.random(len(s))", "u = np.random.random(len(s))")]},
        case=("seeded rng",),
        why="draws from numpy's global generator instead of the rng given (rule draws)",
    ),
    Mistake(
        "subsample_counts_not_frequencies",
        {"q2_subsample": [("freq = counts / counts.sum()", "freq = counts")]},
        case=("p_keep",),
        why="uses raw counts as f(w): every word is thinned to almost nothing (rule p_keep)",
    ),
    Mistake(
        "subsample_keeps_above_complement",
        {"q2_subsample": [("out.append(s[u < keep[s]])", "out.append(s[u > 1 - keep[s]])")]},
        case=("seeded rng",),
        why="the right probability, but not the card's draw rule: other words survive (rule draws)",
    ),
    Mistake(
        "subsample_dtype_dropped",
        {
            "q2_subsample": [
                (
                    "        s = np.asarray(s, dtype=np.int64)\n",
                    "        s = np.asarray(s, dtype=int) if isinstance(s, list) else s\n",
                )
            ]
        },
        case=("int64",),
        why="int32 sentences come back as int32 arrays (rule output)",
    ),
    # q3 context_pairs
    Mistake(
        "window_off_by_one",
        {"q3_context_pairs": [(RANGE, RANGE.replace("i + window + 1", "i + window"))]},
        case=("window",),
        why="the right half of the window stops one short (rule pairs)",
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
        why="pairs every centre with itself (rule pairs)",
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
        why="concatenates the sentences: windows cross sentence boundaries (rule pairs)",
    ),
    Mistake(
        "no_pairs_not_2d",
        {
            "q3_context_pairs": [
                ("return np.array(pairs, dtype=np.int64).reshape(-1, 2)", "return np.array(pairs, dtype=np.int64)")
            ]
        },
        case=("no pair",),
        why="no pair at all gives shape (0,), not the card's (0, 2) (rule empty)",
    ),
    Mistake(
        "pairs_dtype_dropped",
        {
            "q3_context_pairs": [
                ("return np.array(pairs, dtype=np.int64).reshape(-1, 2)", "return np.array(pairs).reshape(-1, 2)")
            ]
        },
        case=("int64",),
        why="no dtype=: int32 sentences give int32 pairs, no pair at all float64 (rules array, empty)",
    ),
    Mistake(
        "pairs_context_order_reversed",
        {"q3_context_pairs": [(RANGE, f"reversed({RANGE})")]},
        case=("order",),
        why="the right pairs with the context positions descending (rule order)",
    ),
    # q4 NegativeSampler
    Mistake(
        "negatives_uniform",
        {"q4_negative_sampler": [(POW, "dtype=torch.float64) ** 0")]},
        case=("probs",),
        why="draws noise words uniformly (rule probs)",
    ),
    Mistake(
        "negatives_unigram",
        {"q4_negative_sampler": [(POW, "dtype=torch.float64)")]},
        case=("probs",),
        why="forgets the ¾ power: noise from the raw unigram distribution (rule probs)",
    ),
    Mistake(
        "negatives_power_hard_coded",
        {"q4_negative_sampler": [(POW, "dtype=torch.float64) ** 0.75")]},
        case=("power",),
        why="the parameter replaced by its default value: another power is ignored (rule power)",
    ),
    Mistake(
        "negatives_shape_k_by_n",
        {"q4_negative_sampler": [(DRAW, DRAW.replace(".reshape(n, k)", ".reshape(k, n)"))]},
        case=("shape",),
        why="the right draws in a (k, n) tensor (rule shape)",
    ),
    Mistake(
        "negatives_squeezed",
        {"q4_negative_sampler": [(DRAW, DRAW.replace(".reshape(n, k)", ".reshape(n, k).squeeze()"))]},
        case=("sample(1, 1)",),
        why="squeeze() drops the axes of size 1: sample(3, 1) is (3,), sample(1, 1) a 0-d tensor (rule shape)",
    ),
    Mistake(
        "negatives_ignore_generator",
        {"q4_negative_sampler": [(DRAW, DRAW.replace(", generator=self.generator", ""))]},
        case=("generator",),
        why="draws from torch's global generator even when one is given (rule generator)",
    ),
    Mistake(
        "negatives_one_row_repeated",
        {
            "q4_negative_sampler": [
                (
                    DRAW,
                    "return torch.multinomial(self.probs, k, replacement=True, generator=self.generator).repeat(n, 1)",
                )
            ]
        },
        case=("independent",),
        why="draws k words and repeats them for every pair (rule draws)",
    ),
    Mistake(
        "negatives_inverse_cdf_ok",
        {
            "q4_negative_sampler": [
                (
                    DRAW,
                    "u = torch.rand(n, k, generator=self.generator, dtype=torch.float64)\n"
                    "        cdf = self.probs.cumsum(0)\n"
                    "        return torch.searchsorted(cdf, u, right=True).clamp_max(len(cdf) - 1)",
                )
            ]
        },
        expect=ok("q4_negative_sampler"),
        public=False,
        why="another exact sampler (inverse CDF on the generator's uniforms): a different stream, the card's draws",
    ),
    Mistake(
        "negatives_per_row_multinomial_ok",
        {
            "q4_negative_sampler": [
                (
                    DRAW,
                    "return torch.multinomial(self.probs.expand(n, -1), k, replacement=True, generator=self.generator)",
                )
            ]
        },
        expect=ok("q4_negative_sampler"),
        public=False,
        why="k draws per row from n copies of probs: a different call, the same distribution",
    ),
    # q5 sgns_loss
    Mistake(
        "loss_mean_over_negatives",
        {"q5_sgns_loss": [(NOISE, NOISE.replace(".sum(-1)", ".mean(-1)"))]},
        case=("B =",),
        why="averages the K noise terms instead of summing them (rule value)",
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
        why="log(sigmoid(x)) is -inf for very negative scores (rule stable)",
    ),
    Mistake(
        "loss_noise_sign",
        {"q5_sgns_loss": [(NOISE, NOISE.replace("F.logsigmoid(-torch", "F.logsigmoid(torch"))]},
        case=("B =",),
        why="rewards the noise words' scores instead of penalising them (rule value)",
    ),
    Mistake(
        "loss_bmm_squeeze",
        {
            "q5_sgns_loss": [
                (NOISE, "    noise = F.logsigmoid(-torch.bmm(negatives, centre.unsqueeze(-1)).squeeze()).sum(-1)")
            ]
        },
        case=("K = 1",),
        why="squeeze() for squeeze(-1): with K = 1 the noise terms lose their axis and the sum runs over the batch "
        "(rule shapes)",
    ),
    Mistake(
        "loss_bmm_squeeze_last_ok",
        {
            "q5_sgns_loss": [
                (NOISE, "    noise = F.logsigmoid(-torch.bmm(negatives, centre.unsqueeze(-1)).squeeze(-1)).sum(-1)")
            ]
        },
        expect=ok("q5_sgns_loss"),
        public=False,
        why="bmm with squeeze(-1): the same scores as the einsum",
    ),
    # q6 sgns_gradient
    Mistake(
        "gradient_of_the_batch_mean",
        {
            "q6_sgns_gradient": [
                (
                    "    return g_centre, g_context, g_negatives",
                    "    b = len(centre)\n    return g_centre / b, g_context / b, g_negatives / b",
                )
            ]
        },
        case=("joined",),
        why="the gradient of the batch mean (1/B) instead of each pair's own (rule per_pair)",
    ),
    Mistake(
        "gradient_context_sign",
        {"q6_sgns_gradient": [("    g_context = (pos - 1) * centre", "    g_context = (1 - pos) * centre")]},
        case=("∂ℓ/∂u_o",),
        why="the sign of the positive term flipped for u_o (rule context)",
    ),
    Mistake(
        "gradient_centre_forgets_noise",
        {"q6_sgns_gradient": [(GCEN, "    g_centre = (pos - 1) * context")]},
        case=("∂ℓ/∂v_c",),
        why="v_c's gradient without the noise words' terms (rule centre)",
    ),
    Mistake(
        "gradient_noise_sigma_of_minus",
        {"q6_sgns_gradient": [(NEGS, NEGS.replace("torch.sigmoid(torch", "torch.sigmoid(-torch"))]},
        case=("∂ℓ/∂u_k",),
        why="σ(−s_k) where the derivative of −log σ(−s) gives σ(s) (rules negatives, centre)",
    ),
    Mistake(
        "gradient_squeezed",
        {
            "q6_sgns_gradient": [
                (NEGS, "    neg = torch.bmm(negatives, centre.unsqueeze(-1)).squeeze().sigmoid().unsqueeze(-1)")
            ]
        },
        case=("K = 1",),
        why="squeeze() for squeeze(-1): with K = 1 the noise axis disappears and the shapes go wrong (rule shapes)",
    ),
    Mistake(
        "gradient_by_autograd",
        {
            "q6_sgns_gradient": [
                (
                    "    pos = torch.sigmoid((centre * context).sum(-1, keepdim=True))\n",
                    "    x = [t.detach().clone().requires_grad_() for t in (centre, context, negatives)]\n"
                    "    return torch.autograd.grad(sgns_loss(*x) * len(centre), x)\n"
                    "    pos = torch.sigmoid((centre * context).sum(-1, keepdim=True))\n",
                )
            ]
        },
        case=("inference_mode",),
        public=True,
        why="asks autograd instead of deriving: the values are right, the exercise is not done (rule closed_form)",
    ),
    Mistake(
        "gradient_one_minus_sigma_of_minus_ok",
        {
            "q6_sgns_gradient": [
                (
                    "    pos = torch.sigmoid((centre * context).sum(-1, keepdim=True))",
                    "    pos = 1 - torch.sigmoid(-(centre * context).sum(-1, keepdim=True))",
                ),
                (NEGS, "    neg = torch.bmm(negatives, centre.unsqueeze(-1)).sigmoid()"),
            ]
        },
        expect=ok("q6_sgns_gradient"),
        public=False,
        why="σ(s) written as 1 − σ(−s), and the noise scores by bmm: the same gradients",
    ),
    # q7 train_sgns
    Mistake(
        "train_never_zeroes",
        {"q7_train_sgns": [("            opt.zero_grad()\n", "")]},
        case=("gradient",),
        why="gradients accumulate over batches (rule fresh)",
    ),
    Mistake(
        "train_uniform_negatives",
        {
            "q7_train_sgns": [
                (NEG, "            negatives = torch.randint(0, len(sampler.probs), (len(batch), cfg.negatives))")
            ]
        },
        case=("sampler",),
        why="ignores the sampler: draws noise words uniformly (rule noise)",
    ),
    Mistake(
        "train_losses_not_averaged",
        {"q7_train_sgns": [("losses.append(total / seen)", "losses.append(total)")]},
        case=("mean loss per epoch",),
        why="returns each epoch's summed loss, not the mean per pair (rule losses)",
    ),
    Mistake(
        "train_losses_unweighted",
        {
            "q7_train_sgns": [
                ("total += float(loss.detach()) * len(batch)", "total += float(loss.detach())"),
                ("seen += len(batch)", "seen += 1"),
            ]
        },
        case=("mean loss per epoch",),
        why="the mean of the batch losses: the smaller last batch weighs as much as a full one (rule losses)",
    ),
    Mistake(
        "train_ignores_optimizer",
        {"q7_train_sgns": [("    opt = optimizer or torch.optim.Adam", "    opt = torch.optim.Adam")]},
        case=("steps",),
        why="always builds its own Adam (rules batches, default)",
    ),
    Mistake(
        "train_adam_default_lr",
        {
            "q7_train_sgns": [
                ("torch.optim.Adam(model.parameters(), lr=cfg.lr)", "torch.optim.Adam(model.parameters())")
            ]
        },
        case=("learning rate",),
        why="the parameter replaced by its default: Adam's own lr = 0.001, not cfg.lr (rule default)",
    ),
    Mistake(
        "train_negatives_detached",
        {"q7_train_sgns": [(STEP, STEP.replace("model.context(negatives))", "model.context(negatives).detach())"))]},
        case=("context",),
        why="the noise words' u rows get no gradient (rule tables)",
    ),
    Mistake(
        "train_centre_context_swapped",
        {
            "q7_train_sgns": [
                (
                    STEP,
                    STEP.replace(
                        "model.centre(batch[:, 0]), model.context(batch[:, 1])",
                        "model.centre(batch[:, 1]), model.context(batch[:, 0])",
                    ),
                )
            ]
        },
        case=("step",),
        why="looks the centre up by the context column and the other way round (rules batches, loss)",
    ),
    Mistake(
        "train_skips_last_batch",
        {"q7_train_sgns": [("        for batch in batches:", "        for batch in batches[:-1]:")]},
        case=("steps",),
        why="drops the smaller last batch of every epoch (rule batches)",
    ),
    Mistake(
        "train_zero_after_step_ok",
        {
            "q7_train_sgns": [
                (
                    "            opt.zero_grad()\n            loss.backward()\n            opt.step()\n",
                    "            loss.backward()\n            opt.step()\n            opt.zero_grad()\n",
                )
            ]
        },
        expect=ok("q7_train_sgns"),
        public=False,
        why="zero_grad after each step instead of before: every step still sees only its own batch's gradients",
    ),
    Mistake(
        "train_one_lookup_and_item_ok",
        {
            "q7_train_sgns": [
                (
                    STEP,
                    "            u = model.context(torch.cat([batch[:, 1:], negatives], 1))\n"
                    "            loss = sgns_loss(model.centre(batch[:, 0]), u[:, 0], u[:, 1:])",
                ),
                ("total += float(loss.detach()) * len(batch)", "total += loss.item() * len(batch)"),
            ]
        },
        expect=ok("q7_train_sgns"),
        public=False,
        why="one lookup of the context table for the contexts and the noise words, loss.item(): the same training",
    ),
    # q8 nearest
    Mistake(
        "nearest_dot_product",
        {"q8_nearest": [(UNIT, "    unit = E")]},
        case=("cosine", "query"),
        why="ranks by the dot product (rule cosine)",
    ),
    Mistake(
        "nearest_includes_itself",
        {"q8_nearest": [('    sims[torch.arange(len(queries)), queries] = -float("inf")\n', "")]},
        case=("query",),
        why="every word is its own nearest neighbour (rule not_itself)",
    ),
    Mistake(
        "nearest_no_clamp",
        {"q8_nearest": [(UNIT, "    unit = E / E.norm(dim=1, keepdim=True)")]},
        case=("zero",),
        why="divides by a zero norm: the zero vector's similarities are nan (the edge-case guard dropped; rule zero)",
    ),
    Mistake(
        "nearest_squeezed",
        {
            "q8_nearest": [
                ("    return top.indices, top.values", "    return top.indices.squeeze(), top.values.squeeze()")
            ]
        },
        case=("k = 1",),
        why="squeeze() turns one query's (1, k) into (k,), and k = 1 into a 0-d tensor (rule shape)",
    ),
    Mistake(
        "cosine_with_normalize_ok",
        {
            "q8_nearest": [(UNIT, "    unit = F.normalize(E, dim=1)")],
            "q9_analogy": [(UNIT, "    unit = F.normalize(E, dim=1)")],
        },
        expect=ok("q8_nearest", "q9_analogy"),
        public=False,
        why="F.normalize instead of dividing by the clamped norm",
    ),
    Mistake(
        "nearest_argsort_ok",
        {
            "q8_nearest": [
                (
                    "    top = sims.topk(k, dim=1)\n    return top.indices, top.values",
                    "    order = sims.argsort(dim=1, descending=True)[:, :k]\n    return order, sims.gather(1, order)",
                )
            ]
        },
        expect=ok("q8_nearest"),
        public=False,
        why="a full sort instead of topk: the same neighbours (the cases have no ties)",
    ),
    # q9 analogy
    Mistake(
        "analogy_returns_query",
        {"q9_analogy": [('    for q in (a, b, c):\n        sims[rows, q] = -float("inf")\n', "")]},
        case=("question",),
        why="does not exclude a, b and c (rule exclude)",
    ),
    Mistake(
        "analogy_unnormalised",
        {"q9_analogy": [(UNIT, "    unit = E")]},
        case=("question",),
        why="adds the raw vectors (and ranks by dot product) (rule unit)",
    ),
    Mistake(
        "analogy_wrong_direction",
        {"q9_analogy": [("    target = unit[b] - unit[a] + unit[c]", "    target = unit[a] - unit[b] + unit[c]")]},
        case=("question",),
        why="a − b + c: the offset taken the wrong way (rule target)",
    ),
    Mistake(
        "analogy_squeezed",
        {
            "q9_analogy": [
                ("    return sims.topk(k, dim=1).indices", "    return sims.topk(k, dim=1).indices.squeeze()")
            ]
        },
        case=("k = 1",),
        why="squeeze() on the answers: one question with k = 1 gives a 0-d tensor (rule shape)",
    ),
    # correct, written differently
    Mistake(
        "pairs_bounds_by_test_ok",
        {
            "q3_context_pairs": [
                (RANGE, "range(i - window, i + window + 1)"),
                ("if j != i:", "if j != i and 0 <= j < len(s):"),
            ]
        },
        expect=ok("q3_context_pairs"),
        public=False,
        why="an equivalent rewrite of the window bounds",
    ),
    Mistake(
        "subsample_one_draw_for_the_corpus_ok",
        {
            "q2_subsample": [
                (
                    "    out = []\n    for s in sentences:\n        s = np.asarray(s, dtype=np.int64)\n"
                    "        u = rng.random(len(s))\n        out.append(s[u < keep[s]])\n    return out",
                    "    arrays = [np.asarray(s, dtype=np.int64) for s in sentences]\n"
                    "    u = np.split(rng.random(sum(map(len, arrays))), np.cumsum([len(s) for s in arrays])[:-1])\n"
                    "    return [s[v < keep[s]] for s, v in zip(arrays, u)]",
                )
            ]
        },
        expect=ok("q2_subsample"),
        public=False,
        why="one rng.random call for the whole corpus, split by sentence: the same uniforms in the same order",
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
