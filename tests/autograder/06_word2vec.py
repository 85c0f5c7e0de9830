"""Hidden checks of lesson 06 (word2vec), on the authoring kit; instructor-only. Probes draw small random corpora,
counts and vectors; train_sgns runs with the reference loss and sampler under spies; cases come from ``ref``."""

from labkit.grader.authoring import (
    OptimizerSpy,
    Recorder,
    check,
    close,
    judge,
    kernel,
    listing,
    probe,
    same_tensors,
    value,
)

GRADING_PARAMETERS = {"TOY_SENTENCES": 1500, "TOY_EPOCHS": 4, "ARTICLES": 100, "EPOCHS": 1}
CELL_TIMEOUT = 120
NOTEBOOK_TIMEOUT = 300
PROBE_TIMEOUT = 60


@kernel
def corpus(rng, vocab, n, max_len):
    """n sentences of word ids < vocab, Zipf-like (repeats, ties), of lengths 0, 1, then 2..max_len."""
    import numpy as np

    p = 1.0 / np.arange(1, vocab + 1)
    lengths = [0, 1] + [int(rng.integers(2, max_len + 1)) for _ in range(n - 2)]
    return [[int(w) for w in rng.choice(vocab, size=k, p=p / p.sum())] for k in lengths]


@kernel
def scaled_vectors(rng, n, d):
    """n random vectors whose lengths differ up to 100× (so the dot product and the cosine rank differently)."""
    import torch

    return torch.tensor(rng.normal(size=(n, d)) * rng.uniform(0.1, 10.0, size=(n, 1)), dtype=torch.float32)


def first_difference(mine, want, what="position"):
    """How the list ``mine`` differs from ``want``: its length, then the first position where they differ."""
    mine = list(mine) if isinstance(mine, (list, tuple)) else []
    want = list(want)
    i = next((i for i, (a, b) in enumerate(zip(mine, want)) if a != b), min(len(mine), len(want)))

    def pick(xs):
        return xs[i] if i < len(xs) else "nothing"

    return f"{len(mine)} (expected {len(want)}); first difference at {what} {i}: {pick(mine)}, expected {pick(want)}"


@probe("q1_build_vocab")
def vocab_of_random_corpora(ns, rng):
    names = [str(w) for w in rng.permutation(["fox", "ant", "owl", "cat", "bee", "elk", "yak", "emu", "dog", "gnu"])]
    sentences = [[names[i] for i in s] for s in corpus(rng, 10, 12, 9)]
    m = int(rng.integers(2, 4))
    out = {"min_count": m, "n": len(sentences)}
    tie = [["owl", "cat", "emu"], ["cat", "owl", "yak", "emu"]]
    for sfx, corpus_, args in (("", sentences, ()), ("_m", sentences, (m,)), ("_tie", tie, ())):  # tie: always tested
        words, counts = ns["build_vocab"](corpus_, *args)
        out.update({"words" + sfx: [str(w) for w in words], "counts" + sfx: counts})
    out["empty"] = len(ns["build_vocab"]([], 1)[0])
    return out


@judge("q1_build_vocab")
def vocab_matches(got, ref, ctx):
    checks = []
    rand = f"{ref['n']} random sentences (an empty one included), min_count = "
    for sfx, case in (
        ("", rand + "1 (the default)"),
        ("_m", rand + str(ref["min_count"])),
        ("_tie", "owl cat emu / cat owl yak emu (owl, cat, emu twice each: a tie), min_count = 1"),
    ):
        checks += [
            check(
                value(got, "words" + sfx) == ref["words" + sfx],
                f"the words in order ({case})",
                f"{case}: your words {first_difference(value(got, 'words' + sfx), ref['words' + sfx])}: most "
                "frequent first, ties alphabetically, words rarer than min_count left out",
                2,
                central=True,
            ),
            close(got, ref, "counts" + sfx, f"the counts ({case})", rtol=0, atol=0, case=case),
        ]
    return checks + [check(value(got, "empty") == 0, "an empty corpus", "build_vocab([]) returned words", weight=0.5)]


@probe("q2_subsample")
def subsample_random_corpora(ns, rng):
    import numpy as np

    counts = np.concatenate([rng.integers(2000, 9000, size=2), rng.integers(1, 200, size=6)])  # two frequent words
    t = float(rng.uniform(0.01, 0.05))
    seed = int(rng.integers(1 << 30))
    sentences = corpus(rng, 8, 10, 12)
    kept = ns["subsample"](sentences, counts, t, np.random.default_rng(seed))
    every = ns["subsample"]([list(range(8)) * 2000], counts, t, np.random.default_rng(seed + 1))[0]
    return {
        "kept": [[int(w) for w in k] for k in kept],
        "lengths": [len(s) for s in sentences],
        "t": t,
        "counts": counts,
        "share": np.bincount(np.asarray(every, dtype=np.int64), minlength=8)[:8] / 2000.0,
    }


@judge("q2_subsample")
def subsample_matches(got, ref, ctx):
    import numpy as np

    counts = np.asarray(ref["counts"], dtype=float)
    t = ref["t"]
    keep = {"share": np.minimum(1.0, np.sqrt(t / (counts / counts.sum())))}
    case = f"counts {listing(ref['counts'].tolist(), 8)}, t = {t:.3g}"

    def word(i):
        return f"word {i[0]} (count {ref['counts'][i[0]]}, P_keep {keep['share'][i[0]]:.3f})"

    return [
        check(
            value(got, "kept") == ref["kept"],
            "the kept words for a seeded rng",
            "one rng.random(len(sentence))"
            f" per sentence, keep where u < P_keep; {case}, sentences of lengths {ref['lengths']}: kept "
            f"sentences {first_difference(value(got, 'kept'), ref['kept'], 'sentence')}",
            2,
            central=True,
        ),
        close(
            got,
            keep,
            "share",
            "the kept share of each word ≈ P_keep = min(1, √(t/f))",
            rtol=0,
            atol=0.08,
            case=f"{case}, every word 2000 times",
            describe=word,
            weight=2,
            central=True,
        ),
    ]


@probe("q3_context_pairs")
def pairs_of_random_sentences(ns, rng):
    import numpy as np

    sentences = corpus(rng, 6, 7, 9)
    windows = [1, int(rng.integers(2, 4))]
    pairs = {
        f"pairs{w}": np.asarray(ns["context_pairs"](sentences, w), np.int64).reshape(-1, 2).tolist() for w in windows
    }
    none = list(np.shape(ns["context_pairs"]([[4], []], 2)))  # the card's "no pair at all", whatever the draw
    return {"windows": windows, "lengths": [len(s) for s in sentences], **pairs, "none": none}


@judge("q3_context_pairs")
def pairs_match(got, ref, ctx):
    from collections import Counter

    checks = []
    for w in ref["windows"]:
        mine = [tuple(p) for p in value(got, f"pairs{w}", [])]
        want = [tuple(p) for p in ref[f"pairs{w}"]]
        extra = Counter(mine) - Counter(want)
        missing = Counter(want) - Counter(mine)
        case = f"window = {w}, sentences of lengths {ref['lengths']}"
        checks += [
            check(
                not extra and not missing,
                f"the pairs of window {w}",
                f"{case}: you returned {len(mine)} "
                f"pairs, expected {len(want)}; missing {listing(list(missing), 4)}, extra "
                f"{listing(list(extra), 4)} (1 ≤ |i − j| ≤ window, in the sentence)",
                2,
                central=True,
            ),
            check(
                mine == want,
                f"their order (window {w})",
                f"{case}: your pairs {first_difference(mine, want, 'row')} (by sentence, centre, context position)",
                0.5,
            ),
        ]
    return checks + [
        check(
            value(got, "none") == [0, 2],
            "shape (0, 2) when there is no pair",
            f"sentences [[4], []] (no pair at all): your array has shape {tuple(value(got, 'none'))}, expected (0, 2)",
            0.5,
        )
    ]


@probe("q4_negative_sampler")
def sampler_of_random_counts(ns, rng):
    import numpy as np
    import torch

    counts = np.concatenate([[3000], rng.integers(1, 300, size=6)])
    seed = int(rng.integers(1 << 30))
    s = ns["NegativeSampler"](counts, generator=torch.Generator().manual_seed(seed))
    out = {"counts": counts, "probs": s.probs, "draws": s.sample(5, 4)}
    big = s.sample(2000, 100)
    out["half"] = ns["NegativeSampler"](counts, 0.5).probs
    return {**out, "freq": np.bincount(np.asarray(big, dtype=np.int64).reshape(-1), minlength=7)[:7] / big.numel()}


@judge("q4_negative_sampler")
def sampler_matches(got, ref, ctx):
    case = f"counts {listing(ref['counts'].tolist(), 7)}"

    def word(i):
        return f"word {i[0]} (count {ref['counts'][i[0]]})"

    shape = list(getattr(value(got, "draws"), "shape", []))
    return [
        check(
            shape == [5, 4],
            "sample(n, k) returns an (n, k) tensor: n rows of k noise words",
            f"{case}: sample(5, 4) returned shape {shape}; expected [5, 4]",
            weight=0.5,
            central=True,
        ),
        close(
            got,
            ref,
            "probs",
            "probs = counts^0.75 / Σ (the default power)",
            rtol=1e-6,
            case=case,
            describe=word,
            weight=3,
            central=True,
        ),
        close(got, ref, "half", "probs with power = 0.5", rtol=1e-6, case=case, describe=word),
        close(
            got,
            ref,
            "draws",
            "sample(5, 4) with a seeded generator",
            rtol=0,
            atol=0,
            case=f"{case}: one "
            "torch.multinomial(probs, n·k, replacement=True, generator=self.generator) call, reshaped (n, k)",
        ),
        close(
            got,
            ref,
            "freq",
            "the frequencies of 200 000 draws follow the noise distribution",
            rtol=0,
            atol=0.01,
            case=case,
            describe=word,
            weight=1.5,
            central=True,
        ),
    ]


@probe("q5_sgns_loss")
def loss_of_random_embeddings(ns, rng):
    import torch

    b, d, k = (int(rng.integers(*r)) for r in ((3, 8), (2, 6), (2, 5)))
    x = [torch.tensor(rng.normal(size=s), dtype=torch.float32) for s in ((b, d), (b, d), (b, k, d))]  # v_c, u_o, u_k
    x[0][0] = 200 * x[0][0] / x[0][0].norm()  # pair 0: scores of about ±1000, finite only with logsigmoid
    x[1][0] = -0.02 * x[0][0]
    x[2][0] = 0.02 * x[0][0]
    x = [t.requires_grad_() for t in x]
    loss = ns["sgns_loss"](*x)
    return {"loss": loss.detach(), "grads": list(torch.autograd.grad(loss, x)), "case": [b, d, k]}


@judge("q5_sgns_loss")
def loss_matches(got, ref, ctx):
    case = "B = {}, d = {}, K = {} (pair 0 with scores of about ±1000)".format(*ref["case"])
    return [
        close(
            got,
            ref,
            "loss",
            "the SGNS loss (mean over pairs, sum over negatives)",
            rtol=1e-4,
            atol=1e-5,
            case=case,
            weight=3,
            central=True,
        ),
        same_tensors(
            got,
            ref,
            "grads",
            "its gradients",
            names=["centre", "context", "negatives"],
            case=case,
            rtol=1e-3,
            atol=1e-5,
            weight=2,
        ),
    ]


@kernel
class SpySampler:
    """The reference NegativeSampler, recording each sample(n, k) call."""

    def __init__(self, cls, counts, seed):
        import torch

        self.inner = cls(counts, generator=torch.Generator().manual_seed(seed))
        self.calls = []
        self.probs = self.inner.probs  # the loop may read it (e.g. to know V); drawing must go through sample()

    def sample(self, n, k):
        self.calls.append([int(n), int(k)])
        return self.inner.sample(n, k)


@probe("q6_train_sgns", uses=["q4_negative_sampler", "q5_sgns_loss"])
def trains_small_problem(ns, rng):
    import numpy as np
    import torch

    from labkit.w2v import SkipGram, W2VConfig

    v = int(rng.integers(8, 14))
    n = int(rng.integers(30, 45))
    seed = int(rng.integers(1 << 30))
    pairs = rng.integers(0, v, size=(n, 2))
    counts = rng.integers(1, 50, size=v)
    cfg = W2VConfig(epochs=2, batch_size=int(rng.integers(6, 11)), negatives=3, lr=0.05, shuffle_seed=seed % 1000)

    def fresh():  # word2vec.c's zero context table would leave the first steps' centre gradients at 0
        model = SkipGram(v, 4, seed=seed)
        torch.nn.init.normal_(model.context.weight, generator=torch.Generator().manual_seed(seed))
        return model, SpySampler(ns["NegativeSampler"], counts, seed)

    def tables(model):
        return {k: t.detach().clone() for k, t in model.state_dict().items()}

    def negatives_shape(a):
        return list(getattr(a.get("negatives"), "shape", []))

    model, sampler = fresh()
    losses = ns["train_sgns"](model, pairs, sampler, cfg, progress=False)
    out = {"losses": np.asarray(losses, dtype=np.float64), "adam": tables(model), "case": [v, n, cfg.batch_size]}
    model, sampler = fresh()
    spy = OptimizerSpy(torch.optim.SGD(model.parameters(), lr=0.5), model.parameters())
    with Recorder(ns, {"sgns_loss": negatives_shape}) as rec:
        ns["train_sgns"](model, pairs, sampler, cfg, optimizer=spy, progress=False)
    return {**out, **spy.evidence(), "sgd": tables(model), "sampled": sampler.calls, "seen": rec.calls["sgns_loss"]}


def epoch(i):
    return f"epoch {i[0]}"


@judge("q6_train_sgns")
def trains_like_the_card(got, ref, ctx):
    v, n, bs = ref["case"]
    adam = f"{v} words, {n} pairs, batch size {bs}, K = 3, 2 epochs, Adam (the default)"
    sgd = f"{v} words, {n} pairs, batch size {bs}, K = 3, 2 epochs, SGD(lr = 0.5) passed as optimizer"
    steps = value(got, "steps")  # the SGD run's
    sampled = value(got, "sampled")
    return [
        same_tensors(got, ref, "adam", "the trained tables", case=adam, rtol=1e-3, atol=1e-5, weight=3, central=True),
        close(
            got,
            ref,
            "losses",
            "the mean loss per epoch",
            rtol=1e-4,
            atol=1e-5,
            case=adam,
            weight=1.5,
            describe=epoch,
            central=True,
        ),  # the card's return value (a mutant found it)
        same_tensors(
            got, ref, "sgd", "training with the optimizer passed in", case=sgd, rtol=1e-3, atol=1e-5, central=True
        ),
        check(
            steps == ref["steps"],
            "one optimizer step per batch",
            f"{sgd}: {steps} steps of the optimizer passed in, expected {ref['steps']}",
        ),
        check(
            value(got, "unzeroed") == 0,
            "gradients zeroed before each step",
            f"{sgd}: {value(got, 'unzeroed')} steps used gradients accumulated over earlier batches",
            weight=0.5,
        ),
        check(
            sampled == ref["sampled"],
            "negatives drawn from the sampler given, (batch size, K) per batch",
            f"{sgd}: you asked the sampler for {listing(sampled or [], 4)} (n, k), expected "
            f"{listing(ref['sampled'], 4)} — sampler.sample(len(batch), cfg.negatives) once per batch",
        ),
        check(
            value(got, "seen") == ref["seen"],
            "sgns_loss once per batch, with (batch, K, d) negatives",
            f"{sgd}: negatives given to sgns_loss had shapes {listing(value(got, 'seen') or [], 3)}, expected "
            f"{listing(ref['seen'], 3)}",
            weight=0.5,
        ),
    ]


@probe("q7_nearest")
def neighbours_of_random_vectors(ns, rng):
    import torch

    E = scaled_vectors(rng, 20, 5)
    k = int(rng.integers(2, 5))
    q = torch.tensor(rng.choice(20, size=4, replace=False))
    ids, sims = ns["nearest"](E, q, k)
    E[int(rng.integers(20))] = 0.0
    return {"ids": ids, "sims": sims, "zero": ns["nearest"](E, q, k)[0], "q": q, "k": k}


@judge("q7_nearest")
def neighbours_match(got, ref, ctx):
    case = f"20 vectors of lengths 0.1–30, queries {ref['q'].tolist()}, k = {ref['k']} (never the query itself)"

    def query(i):
        return f"query {ref['q'][i[0]]}, rank {i[1] + 1}"

    return [
        close(
            got,
            ref,
            "ids",
            "the k nearest words by cosine",
            rtol=0,
            atol=0,
            case=case,
            describe=query,
            weight=2,
            central=True,
        ),
        close(got, ref, "sims", "their cosine similarities", rtol=1e-4, atol=1e-5, case=case, describe=query),
        close(
            got,
            ref,
            "zero",
            "a zero vector among the words",
            rtol=0,
            atol=0,
            case=f"{case}, one word's vector all zeros (clamp the norms)",
            describe=query,
            weight=0.5,
        ),
    ]


@probe("q8_analogy")
def analogies_on_random_vectors(ns, rng):
    import torch

    E = scaled_vectors(rng, 25, 6)
    k = int(rng.integers(2, 4))
    a, b, c = (torch.tensor(rng.integers(0, 25, size=6)) for _ in range(3))
    a[0] = c[0]  # a question with a repeated word
    return {"ids": ns["analogy"](E, a, b, c, k), "abc": torch.stack([a, b, c], 1), "k": k}


@judge("q8_analogy")
def analogies_match(got, ref, ctx):
    import numpy as np

    abc = ref["abc"]
    ids = np.asarray(value(got, "ids", []))
    case = (
        f"25 vectors of lengths 0.1–30, questions (a, b, c) {listing([tuple(r) for r in abc.tolist()])}, k = {ref['k']}"
    )
    query = ids.shape != ref["ids"].shape or any(set(r) & set(q) for r, q in zip(ids.tolist(), abc.tolist()))

    def question(i):
        return f"question {i[0]} {tuple(abc[i[0]].tolist())}, rank {i[1] + 1}"

    return [
        close(
            got,
            ref,
            "ids",
            "the answers: cosine with x̂_b − x̂_a + x̂_c",
            rtol=0,
            atol=0,
            case=case,
            describe=question,
            weight=3,
            central=True,
        ),
        check(not query, "no answer is a query word", f"{case}: an answer is one of its question's a, b, c"),
    ]
