"""Public checks of lesson 06 (word2vec): fast, fixed inputs, hints that teach.

They run in the student's kernel and prove nothing; the hidden checks at grading use other inputs.
"""

from labkit.selfcheck import expect, public_check


@public_check("q1_build_vocab")
def vocab_of_a_tiny_corpus(ns):
    """the vocabulary of three sentences: order, counts, min_count"""
    import numpy as np

    sentences = [["b", "a", "c"], ["c", "a", "d"], ["c", "b"]]
    words, counts = ns["build_vocab"](sentences, min_count=1)
    expect(
        list(words) == ["c", "a", "b", "d"],
        f"got {list(words)}: most frequent first (c 3×), ties (a, b: 2×) "
        "alphabetically, not in the order they first appear",
    )
    expect(isinstance(counts, np.ndarray) and counts.dtype == np.int64, "counts must be a numpy int64 array")
    expect(counts.tolist() == [3, 2, 2, 1], f"counts {counts.tolist()} should be [3, 2, 2, 1], aligned with words")
    words, counts = ns["build_vocab"](sentences, min_count=2)
    expect(list(words) == ["c", "a", "b"], "with min_count = 2 a word seen twice stays (≥), one seen once goes")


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
    none = np.asarray(ns["context_pairs"]([[4], []], 2))
    expect(none.shape == (0, 2), f"[[4], []] has no pair at all: expected an array of shape (0, 2), got {none.shape}")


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


@public_check("q6_train_sgns")
def training_lowers_the_loss(ns):
    """a few epochs on a tiny corpus: one loss per epoch, decreasing"""
    import numpy as np
    import torch

    from labkit.w2v import SkipGram, W2VConfig

    pairs = np.array([[0, 1], [1, 0], [2, 3], [3, 2]] * 16, dtype=np.int64)
    sampler = ns["NegativeSampler"](np.array([4, 4, 4, 4]), generator=torch.Generator().manual_seed(0))
    model = SkipGram(4, 8, seed=0)
    cfg = W2VConfig(epochs=6, batch_size=16, negatives=2, lr=0.05)
    losses = np.asarray(ns["train_sgns"](model, pairs, sampler, cfg, progress=False), dtype=float)
    expect(losses.shape == (6,), f"return one mean loss per epoch: shape (6,), got {losses.shape}")
    expect(
        np.isfinite(losses).all() and losses[-1] < losses[0],
        f"losses {np.round(losses, 3).tolist()} should decrease: zero the gradients, backward, step on every batch",
    )


class _Counting:
    """An optimizer (or sampler) stand-in that counts what the loop asks of it."""

    def __init__(self, inner):
        self.inner, self.steps, self.stale, self.calls, self._zeroed = inner, 0, 0, [], True

    def zero_grad(self, set_to_none=True):
        self._zeroed = True
        self.inner.zero_grad(set_to_none=set_to_none)

    def step(self, closure=None):
        self.stale += not self._zeroed
        self.steps, self._zeroed = self.steps + 1, False
        return self.inner.step()

    def sample(self, n, k):
        self.calls.append((int(n), int(k)))
        return self.inner.sample(n, k)

    def __getattr__(self, name):
        return getattr(self.__dict__["inner"], name)


@public_check("q6_train_sgns")
def training_uses_what_it_is_given(ns):
    """the optimizer passed in steps once per batch on zeroed gradients; noise comes from the sampler"""
    import numpy as np
    import torch

    from labkit.w2v import SkipGram, W2VConfig

    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 0]] * 5, dtype=np.int64)  # 20 pairs: batches of 8, 8, 4
    sampler = _Counting(ns["NegativeSampler"](np.array([1, 2, 3, 4]), generator=torch.Generator().manual_seed(0)))
    model = SkipGram(4, 3, seed=0)
    opt = _Counting(torch.optim.SGD(model.parameters(), lr=0.1))
    ns["train_sgns"](
        model, pairs, sampler, W2VConfig(epochs=2, batch_size=8, negatives=2), optimizer=opt, progress=False
    )
    expect(
        opt.steps == 6,
        f"2 epochs of 20 pairs in batches of 8: {opt.steps} steps of the optimizer passed in, "
        "expected 6 (use `optimizer` when given; one step per batch, the last batch smaller)",
    )
    expect(opt.stale == 0, "some steps used gradients accumulated over earlier batches: zero them every batch")
    expect(
        sampler.calls == [(8, 2), (8, 2), (4, 2)] * 2,
        f"the sampler was asked for {sampler.calls[:4]}…; "
        "expected sampler.sample(len(batch), cfg.negatives) once per batch — never draw noise words yourself",
    )


@public_check("q7_nearest")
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


@public_check("q8_analogy")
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
        ]
    )  # queen crown, and a long 'her' that only the dot product prefers
    got = ns["analogy"](E, torch.tensor([0]), torch.tensor([1]), torch.tensor([2]), 3)
    expect(tuple(got.shape) == (1, 3), f"return shape (Q, k) = (1, 3), got {tuple(got.shape)}")
    expect(
        int(got[0, 0]) == 3,
        f"man : king :: woman : ? gave word {int(got[0, 0])}, expected 3 (queen): "
        "normalise the rows, then x̂_b − x̂_a + x̂_c",
    )
    expect(not ({int(i) for i in got[0]} & {0, 1, 2}), "an answer is a query word: exclude a, b and c")
