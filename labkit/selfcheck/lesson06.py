"""Public checks of lesson 06 (word2vec): fast, fixed inputs, hints that teach.

They run in the student's kernel and prove nothing; the hidden checks at grading use other inputs.
"""

from labkit.selfcheck import expect, public_check


@public_check("q1_build_vocab")
def vocab_of_a_tiny_corpus(ns):
    """the vocabulary of three sentences: order, counts, min_count, an empty corpus"""
    import numpy as np

    sentences = [["b", "a", "c", "a"], ["c", "d"], ["c", "b"]]
    words, counts = ns["build_vocab"](sentences, min_count=1)
    expect(
        list(words) == ["c", "a", "b", "d"],
        f"got {list(words)}: most frequent first (c 3×), ties (a, b: 2×) "
        "alphabetically, not in the order they first appear",
    )
    expect(isinstance(counts, np.ndarray) and counts.dtype == np.int64, "counts must be a numpy int64 array")
    expect(
        counts.tolist() == [3, 2, 2, 1],
        f"counts {counts.tolist()} should be [3, 2, 2, 1], aligned with words (a repeat inside a sentence counts)",
    )
    words, counts = ns["build_vocab"](sentences, min_count=2)
    expect(list(words) == ["c", "a", "b"], "with min_count = 2 a word seen twice stays (≥), one seen once goes")
    for corpus, m in (([], 1), (sentences, 9)):
        words, counts = ns["build_vocab"](corpus, m)
        expect(
            list(words) == [] and isinstance(counts, np.ndarray) and counts.dtype == np.int64 and counts.shape == (0,),
            f"no word in the vocabulary (corpus {corpus}, min_count {m}): expected ([], an int64 array of shape (0,)), "
            f"got ({list(words)}, {getattr(counts, 'dtype', type(counts).__name__)} {getattr(counts, 'shape', '')}) "
            "— numpy cannot infer int64 from an empty list",
        )


@public_check("q2_subsample")
def subsampling_thins_frequent_words(ns):
    """a word that is half the corpus is thinned; rare words are all kept"""
    import numpy as np

    counts = np.array([5000, 10, 10, 10], dtype=np.int64)
    sentence = [0] * 500 + [1, 2, 3] * 5
    kept = ns["subsample"]([sentence], counts, 1e-2, np.random.default_rng(0))
    expect(isinstance(kept, list) and len(kept) == 1, "return a list with one array per sentence")
    k = np.asarray(kept[0])
    share = float((k == 0).sum()) / 500
    expect(
        abs(share - np.sqrt(1e-2 / (5000 / 5030))) < 0.06,
        f"word 0 (f ≈ 0.99, t = 0.01) kept {share:.2f} of the "
        "time; expected about √(t/f) ≈ 0.10 — keep with probability min(1, √(t/f)), not its complement",
    )
    expect(int((k != 0).sum()) == 15, "words with f < t must always be kept (P_keep = 1)")
    again = ns["subsample"]([sentence], counts, 1e-2, np.random.default_rng(0))
    expect(np.array_equal(k, np.asarray(again[0])), "two runs with the same rng seed differ: draw only from rng")


@public_check("q2_subsample")
def subsampling_draws_in_corpus_order(ns):
    """a seeded rng keeps the card's words: one uniform per position, in corpus order, kept when u < P_keep"""
    import numpy as np

    counts = np.array([600, 300, 50, 50], dtype=np.int64)  # P_keep ≈ 0.289, 0.408, 1, 1 with t = 0.05
    sentences = [[0, 1, 2, 0, 1, 3, 0, 0, 1, 2], [], [3, 0, 0, 1, 0, 2]]
    kept = ns["subsample"](sentences, counts, 0.05, np.random.default_rng(3))
    got = [np.asarray(k).tolist() for k in kept]
    expect(
        got == [[0, 1, 2, 1, 3, 0, 2], [], [3, 2]],
        f"counts [600, 300, 50, 50], t = 0.05, rng = np.random.default_rng(3): you kept {got}, expected "
        "[[0, 1, 2, 1, 3, 0, 2], [], [3, 2]] — one rng.random() uniform per position, sentence by sentence, left to "
        "right, and the position kept when u < P_keep",
    )
    typed = ns["subsample"]([np.asarray(x, dtype=np.int32) for x in sentences], counts, 0.05, np.random.default_rng(3))
    kinds = [str(getattr(k, "dtype", type(k).__name__)) for k in typed]
    expect(
        all(isinstance(k, np.ndarray) and k.dtype == np.int64 for k in typed),
        f"the same sentences as int32 arrays: your arrays are {kinds}; return int64 arrays whatever came in",
    )


@public_check("q3_context_pairs")
def pairs_of_one_sentence(ns):
    """the pairs of [10, 11, 12, 13] with window 1, then window 2"""
    import numpy as np

    got = np.asarray(ns["context_pairs"]([[10, 11, 12, 13]], 1))
    want = [[10, 11], [11, 10], [11, 12], [12, 11], [12, 13], [13, 12]]
    expect(
        got.shape == (6, 2),
        f"window 1 on 4 words gives 6 pairs, got shape {got.shape}: 1 ≤ |i − j| ≤ window "
        "(the centre is not its own context; the window includes position i ± window)",
    )
    expect(got.tolist() == want, f"got {got.tolist()}; expected {want} (centre position ascending, then context)")
    two = np.asarray(ns["context_pairs"]([[1, 2, 3], [4]], 2))
    expect(
        two.shape == (6, 2),
        f"[[1, 2, 3], [4]] with window 2: expected 6 pairs, got {len(two)} — windows stay "
        "inside their sentence, and a one-word sentence has none",
    )
    none = ns["context_pairs"]([[4], []], 2)
    expect(
        isinstance(none, np.ndarray) and none.shape == (0, 2) and none.dtype == np.int64,
        f"[[4], []] has no pair at all: expected an int64 array of shape (0, 2), got "
        f"{getattr(none, 'dtype', type(none).__name__)} {np.shape(none)}",
    )
    typed = ns["context_pairs"]([np.array([1, 2, 3], dtype=np.int32)], 1)
    expect(
        isinstance(typed, np.ndarray) and typed.dtype == np.int64,
        f"an int32 sentence gave {getattr(typed, 'dtype', type(typed).__name__)} pairs: return int64 whatever came in",
    )


@public_check("q4_negative_sampler")
def noise_distribution_is_unigram_to_three_quarters(ns):
    """probs ∝ count^0.75, and draws follow them"""
    import numpy as np
    import torch

    counts = np.array([16, 1, 81], dtype=np.int64)
    s = ns["NegativeSampler"](counts, generator=torch.Generator().manual_seed(0))
    want = np.array([8.0, 1.0, 27.0]) / 36
    expect(isinstance(s.probs, torch.Tensor) and s.probs.dtype == torch.float64, "self.probs: a float64 torch tensor")
    expect(
        np.allclose(s.probs.numpy(), want),
        f"probs {np.round(s.probs.numpy(), 4).tolist()} should be "
        f"{np.round(want, 4).tolist()}: counts ** 0.75 (the default power), normalised to sum to 1",
    )
    draws = s.sample(4000, 5)
    expect(
        tuple(draws.shape) == (4000, 5) and draws.dtype == torch.int64, "sample(n, k) returns an int64 (n, k) tensor"
    )
    freq = np.bincount(draws.flatten().numpy(), minlength=3) / draws.numel()
    expect(np.abs(freq - want).max() < 0.02, f"draw frequencies {np.round(freq, 3).tolist()} do not follow probs")


@public_check("q4_negative_sampler")
def sampler_power_shape_and_generator(ns):
    """another power, sample(1, 1) and sample(3, 1), and draws that come from the generator given"""
    import numpy as np
    import torch

    counts = np.array([16, 1, 81], dtype=np.int64)
    cls = ns["NegativeSampler"]
    one = cls(counts, power=1.0).probs
    expect(
        np.allclose(np.asarray(one), counts / counts.sum()),
        f"power = 1: probs {np.round(np.asarray(one), 4).tolist()} should be the unigram distribution "
        f"{np.round(counts / counts.sum(), 4).tolist()} — use the power passed in",
    )
    s = cls(counts, generator=torch.Generator().manual_seed(0))
    shapes = [tuple(s.sample(n, k).shape) for n, k in ((1, 1), (3, 1))]
    expect(shapes == [(1, 1), (3, 1)], f"sample(1, 1) and sample(3, 1) gave shapes {shapes}; expected (1, 1), (3, 1)")

    def draws(gen=None):
        return cls(counts, generator=gen).sample(8, 4).tolist()

    a = draws(torch.Generator().manual_seed(5))
    torch.manual_seed(1)
    b = draws(torch.Generator().manual_seed(5))
    expect(a == b, "two samplers with generators seeded alike drew different words: draw from self.generator")
    torch.manual_seed(2)
    c = draws()
    torch.manual_seed(2)
    d = draws()
    torch.manual_seed(3)
    e = draws()
    expect(c == d and c != e, "generator=None: the draws must come from torch's global generator (torch.manual_seed)")


@public_check("q5_sgns_loss")
def loss_of_known_scores(ns):
    """the loss of one pair with known scores, and of huge scores"""
    import math

    import torch

    v = torch.tensor([[1.0, 0.0]])
    got = ns["sgns_loss"](v, torch.tensor([[2.0, 0.0]]), torch.tensor([[[1.0, 0.0], [-3.0, 0.0]]]))

    def sp(x):  # −log σ(−x)
        return math.log1p(math.exp(x))

    want = sp(-2.0) + sp(1.0) + sp(-3.0)
    expect(isinstance(got, torch.Tensor) and got.dim() == 0, "return a scalar tensor (the mean over the batch)")
    expect(
        abs(float(got) - want) < 1e-5,
        f"scores: positive 2, negatives 1 and −3: expected {want:.4f}, got "
        f"{float(got):.4f} — −log σ(positive) − Σ_k log σ(−negative_k)",
    )
    big = ns["sgns_loss"](v * 1000, torch.tensor([[-1.0, 0.0]]), torch.tensor([[[1.0, 0.0]]]))
    expect(math.isfinite(float(big)), "scores of ±1000 give inf/nan: use F.logsigmoid, not log(sigmoid(·))")
    three = ns["sgns_loss"](
        torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
        torch.tensor([[2.0, 0.0], [0.0, -1.0], [0.5, 0.5]]),
        torch.tensor([[[1.0, 0.0]], [[0.0, 2.0]], [[-1.0, 0.0]]]),
    )
    want3 = (sp(-2.0) + sp(1.0) + sp(1.0) + sp(2.0) + sp(-1.0) + sp(-1.0)) / 3
    expect(
        isinstance(three, torch.Tensor) and three.dim() == 0 and abs(float(three) - want3) < 1e-5,
        f"B = 3 pairs with K = 1 noise word each: expected a 0-d tensor {want3:.4f}, got {three!r} — "
        "keep the K axis when K = 1 (squeeze(-1), not squeeze())",
    )


@public_check("q6_sgns_gradient")
def gradient_matches_autograd(ns):
    """your gradients against autograd on equation 2, for a batch, for one pair alone, and with K = 1"""
    import torch
    import torch.nn.functional as F

    def autograd(*x):
        x = [t.clone().requires_grad_() for t in x]
        s_o = (x[0] * x[1]).sum(-1)
        s_k = (x[2] * x[0][:, None, :]).sum(-1)
        total = -(F.logsigmoid(s_o) + F.logsigmoid(-s_k).sum(-1)).sum()  # the sum of the per-pair losses
        return torch.autograd.grad(total, x)

    g = torch.Generator().manual_seed(0)
    for b, k in ((4, 3), (1, 1), (3, 1)):
        x = [torch.randn(s, generator=g, dtype=torch.float64) for s in ((b, 2), (b, 2), (b, k, 2))]
        with torch.no_grad():
            yours = ns["sgns_gradient"](*x)
        want = autograd(*x)
        for name, mine, w in zip(("v_c", "u_o", "u_k"), yours, want):
            expect(
                tuple(mine.shape) == tuple(w.shape),
                f"B = {b}, K = {k}: your ∂ℓ/∂{name} has shape {tuple(mine.shape)}, expected {tuple(w.shape)}",
            )
            expect(
                torch.allclose(mine.double(), w, atol=1e-8),
                f"B = {b}, K = {k}: your ∂ℓ/∂{name} differs from autograd by "
                f"{float((mine.double() - w).abs().max()):.3g} — each row is its own pair's "
                "gradient (no 1/B); check the signs and the σ of each term",
            )
    try:
        with torch.inference_mode():
            ns["sgns_gradient"](*[torch.ones(s, dtype=torch.float64) for s in ((2, 2), (2, 2), (2, 1, 2))])
    except RuntimeError as exc:
        expect(
            False,
            f"under torch.inference_mode() your sgns_gradient raised {exc!s:.80}: use your formulas, not autograd",
        )


class _Counting:
    """An optimizer (or sampler) stand-in that counts what the loop asks of it, and which rows of each table
    had a gradient at every step."""

    def __init__(self, inner, model=None):
        self.inner, self.model, self.steps, self.stale, self.calls, self.rows = inner, model, 0, 0, [], []
        self._zeroed = True

    def zero_grad(self, set_to_none=True):
        self._zeroed = True
        self.inner.zero_grad(set_to_none=set_to_none)

    def step(self, closure=None):
        import torch

        if self.model is not None:
            tables = (self.model.centre.weight, self.model.context.weight)
            self.rows.append(
                [[] if t.grad is None else torch.nonzero(t.grad.abs().sum(1)).flatten().tolist() for t in tables]
            )
        self.stale += not self._zeroed
        self.steps, self._zeroed = self.steps + 1, False
        return self.inner.step()

    def sample(self, n, k):
        self.calls.append((int(n), int(k)))
        return self.inner.sample(n, k)

    def __getattr__(self, name):
        return getattr(self.__dict__["inner"], name)


class _Fixed:
    """A sampler whose noise words are always word 3 (so the check knows which rows must get a gradient)."""

    def __init__(self):
        import torch

        self.probs = torch.full((5,), 0.2, dtype=torch.float64)

    def sample(self, n, k):
        import torch

        return torch.full((n, k), 3, dtype=torch.int64)


@public_check("q7_train_sgns")
def training_lowers_the_loss(ns):
    """a few epochs on a tiny corpus: one loss per epoch, decreasing"""
    import numpy as np
    import torch

    from labkit.w2v import SkipGram, W2VConfig, minibatches

    pairs = np.array([[0, 1], [1, 0], [2, 3], [3, 2]] * 16, dtype=np.int64)
    sampler = ns["NegativeSampler"](np.array([4, 4, 4, 4]), generator=torch.Generator().manual_seed(0))
    model = SkipGram(4, 8, seed=0)
    cfg = W2VConfig(epochs=6, batch_size=16, negatives=2, lr=0.05)
    losses = np.asarray(ns["train_sgns"](model, minibatches(pairs, 16, 6), sampler, cfg, progress=False), dtype=float)
    expect(losses.shape == (6,), f"return one mean loss per epoch: shape (6,), got {losses.shape}")
    expect(
        np.isfinite(losses).all() and losses[-1] < losses[0],
        f"losses {np.round(losses, 3).tolist()} should decrease: zero the gradients, backward, step on every batch",
    )


@public_check("q7_train_sgns")
def training_uses_what_it_is_given(ns):
    """the optimizer passed in steps once per batch, in order, on zeroed gradients; noise comes from the sampler"""
    import numpy as np
    import torch

    from labkit.w2v import SkipGram, W2VConfig

    pairs = torch.tensor([[0, 1], [1, 2], [2, 3], [3, 0]] * 5)  # 20 pairs: batches of 8, 8, 4
    epochs = [list(pairs.split(8)), list(pairs.flip(0).split(8))]
    sampler = _Counting(ns["NegativeSampler"](np.array([1, 2, 3, 4]), generator=torch.Generator().manual_seed(0)))
    model = SkipGram(4, 3, seed=0)
    torch.nn.init.normal_(model.context.weight, generator=torch.Generator().manual_seed(0))
    opt = _Counting(torch.optim.SGD(model.parameters(), lr=0.1), model)
    ns["train_sgns"](
        model, epochs, sampler, W2VConfig(epochs=2, batch_size=8, negatives=2), optimizer=opt, progress=False
    )
    expect(
        opt.steps == 6,
        f"2 epochs of 20 pairs in batches of 8: {opt.steps} steps of the optimizer passed in, "
        "expected 6 (use `optimizer` when given; one step per batch, the last batch smaller)",
    )
    expect(opt.stale == 0, "some steps used gradients accumulated over earlier batches: zero them every batch")
    want = [sorted(set(b[:, 0].tolist())) for e in epochs for b in e]
    got = [r[0] for r in opt.rows]
    expect(got == want, f"the centre rows with a gradient at each step: {got}, expected {want} (the batches, in order)")
    expect(
        sampler.calls == [(8, 2), (8, 2), (4, 2)] * 2,
        f"the sampler was asked for {sampler.calls[:4]}…; "
        "expected sampler.sample(len(batch), cfg.negatives) once per batch — never draw noise words yourself",
    )


@public_check("q7_train_sgns")
def training_reaches_both_tables_and_weighs_batches(ns):
    """the noise words' rows get gradients; a small last batch weighs less; the default Adam runs at cfg.lr"""
    import numpy as np
    import torch

    from labkit.w2v import SkipGram, W2VConfig

    model = SkipGram(5, 3, seed=0)
    torch.nn.init.normal_(model.context.weight, generator=torch.Generator().manual_seed(1))
    batches = [torch.tensor([[0, 1], [2, 1]]), torch.tensor([[4, 0]])]
    opt = _Counting(torch.optim.SGD(model.parameters(), lr=0.0), model)  # lr 0: the tables never change
    cfg = W2VConfig(negatives=2, lr=0.05)
    losses = ns["train_sgns"](model, [batches], _Fixed(), cfg, optimizer=opt, progress=False)
    expect(
        len(opt.rows) == 2 and opt.rows[0] == [[0, 2], [1, 3]],
        f"batch [[0, 1], [2, 1]] with noise word 3: rows with a gradient (centre table, context table) "
        f"{opt.rows[:1]}, expected [[0, 2], [1, 3]] — u of the noise words must get gradients too",
    )
    with torch.no_grad():
        u, v = model.context.weight, model.centre.weight
        noise = u[torch.tensor([[3, 3]])]
        each = [float(ns["sgns_loss"](v[c : c + 1], u[o : o + 1], noise)) for c, o in ((0, 1), (2, 1), (4, 0))]
    got = float(np.asarray(losses, dtype=float).reshape(-1)[0])
    expect(
        abs(got - np.mean(each)) < 1e-5,
        f"batches of 2 pairs and 1 pair: your epoch loss {got:.5f}, expected the mean over the 3 pairs "
        f"{np.mean(each):.5f} (each batch's loss weighted by its size)",
    )
    lrs, original = [], torch.optim.Adam

    class Adam(original):
        def step(self, *args, **kwargs):
            lrs.append(self.param_groups[0]["lr"])
            return super().step(*args, **kwargs)

    torch.optim.Adam = Adam
    try:
        ns["train_sgns"](SkipGram(5, 3, seed=0), [batches], _Fixed(), cfg, progress=False)
    finally:
        torch.optim.Adam = original
    expect(
        lrs == [0.05, 0.05],
        f"optimizer=None: your Adam stepped at learning rates {lrs}; expected cfg.lr = 0.05 at both steps",
    )


@public_check("q8_nearest")
def neighbours_by_cosine(ns):
    """cosine ranks a short vector in the right direction above a long one off it"""
    import torch

    E = torch.tensor([[1.0, 0.0], [0.1, 0.0], [5.0, 5.0], [0.0, 1.0]])
    ids, sims = ns["nearest"](E, torch.tensor([0]), 2)
    expect(tuple(ids.shape) == (1, 2), f"ids should have shape (Q, k) = (1, 2), got {tuple(ids.shape)}")
    expect(
        ids[0].tolist() == [1, 2],
        f"neighbours of word 0 = (1, 0): got {ids[0].tolist()}, expected [1, 2] — "
        "cosine (word 1 points the same way), not the dot product; and never the query itself",
    )
    expect(abs(float(sims[0, 0]) - 1.0) < 1e-5, "the similarity of parallel vectors is 1 (divide by both norms)")
    Z = torch.tensor([[1.0, 0.0], [0.0, 0.0], [-1.0, 0.5], [0.6, 0.8]])  # word 1 was never trained
    ids, sims = ns["nearest"](Z, torch.tensor([0, 3]), 3)
    expect(
        torch.isfinite(sims).all() and ids[:, 1].tolist() == [1, 1] and sims[:, 1].abs().max() < 1e-6,
        f"a zero vector (word 1) must have similarity 0 and rank where 0 ranks: got ids {ids.tolist()}, sims "
        f"{[[round(float(x), 3) for x in r] for r in sims]} — clamp the norms (never divide by 0)",
    )
    ids, sims = ns["nearest"](E, torch.tensor([3]), 1)
    expect(
        tuple(ids.shape) == (1, 1) == tuple(sims.shape),
        f"one query, k = 1: shapes {tuple(ids.shape)}, {tuple(sims.shape)}; expected (1, 1)",
    )


@public_check("q9_analogy")
def man_king_woman(ns):
    """man : king :: woman : queen on hand-made vectors"""
    import torch

    man, woman, royal = torch.tensor([1.0, 0, 0]), torch.tensor([0, 1.0, 0]), torch.tensor([0, 0, 1.0])
    E = torch.stack(
        [
            man,
            5 * (man + royal),
            woman,
            woman + royal,
            royal * 0.1 + man * 0.05,  # man king woman
            torch.tensor([0.0, 3.0, 4.0]),
            woman - royal,
        ]
    )  # queen crown, a long 'her' that only the dot product prefers, and a 'peasant' that only a − b + c prefers
    got = ns["analogy"](E, torch.tensor([0]), torch.tensor([1]), torch.tensor([2]), 3)
    expect(tuple(got.shape) == (1, 3), f"return shape (Q, k) = (1, 3), got {tuple(got.shape)}")
    expect(
        int(got[0, 0]) == 3,
        f"man : king :: woman : ? gave word {int(got[0, 0])}, expected 3 (queen): "
        "normalise the rows, then x̂_b − x̂_a + x̂_c",
    )
    expect(not ({int(i) for i in got[0]} & {0, 1, 2}), "an answer is a query word: exclude a, b and c")
    one = ns["analogy"](E, torch.tensor([0]), torch.tensor([1]), torch.tensor([2]), 1)
    expect(
        tuple(one.shape) == (1, 1) and one.dtype == torch.int64,
        f"one question, k = 1: got {one.dtype} {tuple(one.shape)}, expected int64 (1, 1)",
    )
