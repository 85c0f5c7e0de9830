"""Hidden checks of lesson 06 (word2vec), on the authoring kit; instructor-only. Probes draw small random corpora,
counts and vectors; train_sgns runs with the reference loss and sampler under spies; cases come from ``ref``.
Every check names the card rule it judges (``rule=``)."""

from labkit.grader.authoring import (
    OptimizerSpy,
    Recorder,
    all_of,
    check,
    close,
    judge,
    kernel,
    listing,
    optimizer_lrs,
    probe,
    same_tensors,
    tagged,
    value,
)

GRADING_PARAMETERS = {"TOY_SENTENCES": 1500, "TOY_EPOCHS": 4, "ARTICLES": 100, "EPOCHS": 1, "ABLATION_SEEDS": 2}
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


@kernel
def kind(x):
    """What a returned value is, in words a student reads: 'ndarray int64 (0,)', 'Tensor torch.int64 (5, 4)'."""
    shape = tuple(getattr(x, "shape", ())) if hasattr(x, "shape") else len(x) if isinstance(x, (list, tuple)) else ""
    return f"{type(x).__name__} {getattr(x, 'dtype', '')} {shape}".strip()


def first_difference(mine, want, what="position"):
    """How the list ``mine`` differs from ``want``: its length, then the first position where they differ."""
    mine = list(mine) if isinstance(mine, (list, tuple)) else []
    want = list(want)
    i = next((i for i, (a, b) in enumerate(zip(mine, want)) if a != b), min(len(mine), len(want)))

    def pick(xs):
        return xs[i] if i < len(xs) else "nothing"

    return f"{len(mine)} (expected {len(want)}); first difference at {what} {i}: {pick(mine)}, expected {pick(want)}"


# ---------------------------------------------------------------- q1


@probe("q1_build_vocab")
def vocab_of_random_corpora(ns, rng):
    names = [str(w) for w in rng.permutation(["fox", "ant", "owl", "cat", "bee", "elk", "yak", "emu", "dog", "gnu"])]
    sentences = [[names[i] for i in s] for s in corpus(rng, 10, 12, 9)]
    m = int(rng.integers(2, 4))
    out = {"min_count": m, "n": len(sentences)}
    tie = [["owl", "cat", "emu", "owl"], ["cat", "yak", "emu"]]  # always tested: a tie, a repeat inside a sentence
    for sfx, corpus_, args in (("", sentences, ()), ("_m", sentences, (m,)), ("_tie", tie, ())):
        words, counts = ns["build_vocab"](corpus_, *args)
        out.update({"words" + sfx: [str(w) for w in words], "counts" + sfx: counts, "kind" + sfx: kind(counts)})
    for sfx, corpus_, m_ in (("_empty", [], 1), ("_none", tie, 5)):  # nothing at all; nothing reaches min_count
        words, counts = ns["build_vocab"](corpus_, m_)
        out.update({"words" + sfx: [str(w) for w in words], "kind" + sfx: kind(counts)})
    return out


@judge("q1_build_vocab")
def vocab_matches(got, ref, ctx):
    checks = []
    rand = f"{ref['n']} random sentences (an empty one included), min_count = "
    for sfx, case, rule in (
        ("", rand + "1 (the default)", "order"),
        ("_m", rand + str(ref["min_count"]), "min_count"),
        ("_tie", "owl cat emu owl / cat yak emu (owl, cat, emu twice each: a tie), min_count = 1", "order"),
    ):
        checks += [
            check(
                value(got, "words" + sfx) == ref["words" + sfx],
                f"the words in order ({case})",
                f"{case}: your words {first_difference(value(got, 'words' + sfx), ref['words' + sfx])}: most "
                "frequent first, ties alphabetically, words rarer than min_count left out",
                2,
                rule=rule,
            ),
            close(got, ref, "counts" + sfx, f"the counts ({case})", rtol=0, atol=0, case=case, rule="counts"),
            check(
                value(got, "kind" + sfx) == ref["kind" + sfx],
                f"counts is a numpy int64 array ({case})",
                f"{case}: your counts are a {value(got, 'kind' + sfx)}, expected a {ref['kind' + sfx]}",
                0.5,
                rule="counts",
            ),
        ]
    for sfx, case in (("_empty", "build_vocab([])"), ("_none", "owl cat emu owl / cat yak emu with min_count = 5")):
        mine = (value(got, "words" + sfx), value(got, "kind" + sfx))
        want = (ref["words" + sfx], ref["kind" + sfx])
        checks.append(
            check(
                mine == want,
                f"no word in the vocabulary ({case})",
                f"{case}: you returned words {mine[0]} and counts of type {mine[1]}; expected [] and a {want[1]} "
                "(an empty list has no integers for numpy to infer int64 from)",
                rule="empty",
            )
        )
    return checks


# ---------------------------------------------------------------- q2


@probe("q2_subsample")
def subsample_random_corpora(ns, rng):
    import numpy as np

    counts = np.concatenate([rng.integers(2000, 9000, size=2), rng.integers(1, 200, size=6)])  # two frequent words
    t = float(rng.uniform(0.01, 0.05))
    seed = int(rng.integers(1 << 30))
    sentences = corpus(rng, 8, 10, 12)
    kept = ns["subsample"](sentences, counts, t, np.random.default_rng(seed))
    int32 = [np.asarray(s, dtype=np.int32) for s in sentences]  # the card allows int arrays of any integer type
    typed = ns["subsample"](int32, counts, t, np.random.default_rng(seed))
    every = ns["subsample"]([list(range(8)) * 2000], counts, t, np.random.default_rng(seed + 1))[0]
    return {
        "kept": [[int(w) for w in k] for k in kept],
        "kinds": [kind(k) for k in kept] if isinstance(kept, list) else [kind(kept)],
        "typed": [kind(k) for k in typed] if isinstance(typed, list) else [kind(typed)],
        "lengths": [len(s) for s in sentences],
        "t": t,
        "counts": counts,
        "share": np.bincount(np.asarray(every, dtype=np.int64), minlength=8)[:8] / 2000.0,
    }


def int64_kinds(kinds):
    return [k.split(" ")[:2] == ["ndarray", "int64"] for k in kinds]


@judge("q2_subsample")
def subsample_matches(got, ref, ctx):
    import numpy as np

    counts = np.asarray(ref["counts"], dtype=float)
    t = ref["t"]
    keep = {"share": np.minimum(1.0, np.sqrt(t / (counts / counts.sum())))}
    case = f"counts {listing(ref['counts'].tolist(), 8)}, t = {t:.3g}"

    def word(i):
        return f"word {i[0]} (count {ref['counts'][i[0]]}, P_keep {keep['share'][i[0]]:.3f})"

    kinds = list(value(got, "kinds", [])) + list(value(got, "typed", []))
    bad = [k for k, ok in zip(kinds, int64_kinds(kinds)) if not ok]
    return [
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
            rule="p_keep",
        ),
        check(
            value(got, "kept") == ref["kept"],
            "the kept words for a seeded rng",
            f"{case}, sentences of lengths {ref['lengths']}: kept sentences "
            f"{first_difference(value(got, 'kept'), ref['kept'], 'sentence')} — one rng uniform per position, "
            "in corpus order, the position kept when u < P_keep",
            2,
            rule="draws",
        ),
        check(
            len(kinds) == 2 * len(ref["lengths"]) and not bad,
            "one int64 array per sentence",
            f"{case}, sentences of lengths {ref['lengths']} given as lists and as int32 arrays: you returned "
            f"{listing(bad or kinds, 3)}; expected {len(ref['lengths'])} numpy int64 arrays each time",
            rule="output",
        ),
    ]


# ---------------------------------------------------------------- q3


@probe("q3_context_pairs")
def pairs_of_random_sentences(ns, rng):
    import numpy as np

    sentences = corpus(rng, 6, 7, 9)
    windows = [1, int(rng.integers(2, 4))]
    pairs = {
        f"pairs{w}": np.asarray(ns["context_pairs"](sentences, w), np.int64).reshape(-1, 2).tolist() for w in windows
    }
    typed = ns["context_pairs"]([np.asarray(s, dtype=np.int32) for s in sentences], 2)
    none = ns["context_pairs"]([[4], []], 2)  # the card's "no pair at all", whatever the draw
    return {
        "windows": windows,
        "lengths": [len(s) for s in sentences],
        **pairs,
        "typed": kind(typed),
        "none": kind(none),
    }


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
                rule="pairs",
            ),
            check(
                mine == want,
                f"their order (window {w})",
                f"{case}: your pairs {first_difference(mine, want, 'row')} (by sentence, centre, context position)",
                0.5,
                rule="order",
            ),
        ]
    return checks + [
        check(
            value(got, "typed") == ref["typed"],
            "a numpy int64 array (N, 2)",
            f"sentences of lengths {ref['lengths']} as int32 arrays, window 2: you returned a {value(got, 'typed')}, "
            f"expected a {ref['typed']}",
            0.5,
            rule="array",
        ),
        check(
            value(got, "none") == ref["none"],
            "an int64 array of shape (0, 2) when there is no pair",
            f"sentences [[4], []] (no pair at all): you returned a {value(got, 'none')}, expected a {ref['none']}",
            0.5,
            rule="empty",
        ),
    ]


# ---------------------------------------------------------------- q4


@probe("q4_negative_sampler")
def sampler_of_random_counts(ns, rng):
    import numpy as np
    import torch

    cls = ns["NegativeSampler"]
    counts = np.concatenate([[3000], rng.integers(1, 300, size=6)])
    seed = int(rng.integers(1 << 30))
    s = cls(counts, generator=torch.Generator().manual_seed(seed))
    out = {"counts": counts, "probs": s.probs, "probs_kind": kind(s.probs)}
    out["shapes"] = [kind(s.sample(n, k)) for n, k in ((5, 4), (1, 1), (3, 1))]
    big = np.asarray(s.sample(20000, 10), dtype=np.int64).reshape(20000, 10)
    out["freq"] = np.bincount(big.reshape(-1), minlength=7)[:7] / big.size
    out["within"] = np.bincount(7 * big[:, 0] + big[:, 1], minlength=49)[:49] / 20000.0
    out["across"] = np.bincount(7 * big[:-1, 0] + big[1:, 0], minlength=49)[:49] / 19999.0
    out["half"] = cls(counts, 0.5).probs
    out["one"] = cls(counts, power=1.0).probs

    def draws(gen=None):
        return np.asarray(cls(counts, generator=gen).sample(6, 5), dtype=np.int64).tolist()

    a = draws(torch.Generator().manual_seed(seed + 1))
    torch.manual_seed(seed + 2)  # the global generator moves on: a seeded sampler must not care
    b = draws(torch.Generator().manual_seed(seed + 1))
    c = draws(torch.Generator().manual_seed(seed + 3))
    torch.manual_seed(seed + 4)
    d = draws()
    torch.manual_seed(seed + 4)
    e = draws()
    torch.manual_seed(seed + 5)
    f = draws()
    out["generator"] = [a == b, a != c, d == e, d != f]
    return out


@judge("q4_negative_sampler")
def sampler_matches(got, ref, ctx):
    import numpy as np

    case = f"counts {listing(ref['counts'].tolist(), 7)}"
    p = np.asarray(ref["probs"], dtype=float)
    want = {"freq": p, "within": np.outer(p, p).reshape(-1), "across": np.outer(p, p).reshape(-1)}

    def word(i):
        return f"word {i[0]} (count {ref['counts'][i[0]]})"

    def pair(i):
        return f"words ({i[0] // 7}, {i[0] % 7})"

    gen = list(value(got, "generator", [False] * 4))
    gen_why = [
        "two samplers whose generators had the same seed drew different words (after torch.manual_seed moved the "
        "global generator): draw from self.generator",
        "two different seeds drew the same words",
        "generator=None: the same torch.manual_seed gave different words — use torch's global generator",
        "generator=None: two different torch.manual_seed gave the same words — use torch's global generator",
    ]
    return [
        close(
            got,
            ref,
            "probs",
            "probs = counts^0.75 / Σ (the default power)",
            rtol=1e-6,
            case=case,
            describe=word,
            weight=3,
            rule="probs",
        ),
        check(
            value(got, "probs_kind") == ref["probs_kind"],
            "probs is a float64 tensor (V,)",
            f"{case}: self.probs is a {value(got, 'probs_kind')}, expected a {ref['probs_kind']}",
            0.5,
            rule="probs",
        ),
        close(got, ref, "half", "probs with power = 0.5", rtol=1e-6, case=case, describe=word, rule="power"),
        close(got, ref, "one", "probs with power = 1", rtol=1e-6, case=case, describe=word, rule="power"),
        check(
            value(got, "shapes") == ref["shapes"],
            "sample(n, k) returns an int64 tensor of shape (n, k)",
            f"{case}: sample(5, 4), sample(1, 1), sample(3, 1) returned {value(got, 'shapes')}; expected "
            f"{ref['shapes']}",
            rule="shape",
        ),
        close(
            got,
            want,
            "freq",
            "the frequencies of 200 000 draws follow the noise distribution",
            rtol=0,
            atol=0.01,
            case=case,
            describe=word,
            weight=1.5,
            rule="draws",
        ),
        close(
            got,
            want,
            "within",
            "two draws of one row are independent",
            rtol=0,
            atol=0.02,
            case=f"{case}, sample(20000, 10): columns 0 and 1",
            describe=pair,
            rule="draws",
        ),
        close(
            got,
            want,
            "across",
            "draws of consecutive rows are independent",
            rtol=0,
            atol=0.02,
            case=f"{case}, sample(20000, 10): column 0 of rows i and i + 1",
            describe=pair,
            rule="draws",
        ),
        check(
            len(gen) == 4 and all(g is True for g in gen),
            "the draws come from the sampler's generator",
            f"{case}, sample(6, 5): " + "; ".join(w for g, w in zip(gen + [False] * 4, gen_why) if g is not True),
            1.5,
            rule="generator",
        ),
    ]


# ---------------------------------------------------------------- q5


@probe("q5_sgns_loss")
def loss_of_random_embeddings(ns, rng):
    import torch

    def run(x):
        x = [t.requires_grad_() for t in x]
        loss = ns["sgns_loss"](*x)
        return {"loss": loss.detach(), "dim": int(loss.dim()), "grads": list(torch.autograd.grad(loss, x))}

    def draw(b, d, k):
        return [torch.tensor(rng.normal(size=s), dtype=torch.float32) for s in ((b, d), (b, d), (b, k, d))]

    b, d, k = (int(rng.integers(*r)) for r in ((3, 8), (2, 6), (2, 5)))
    out = {"case": [b, d, k], "main": run(draw(b, d, k))}
    x = draw(2, 3, 2)
    x[0][0] = 200 * x[0][0] / x[0][0].norm()  # pair 0: scores of about ±1000, finite only with logsigmoid
    x[1][0] = -0.02 * x[0][0]
    x[2][0] = 0.02 * x[0][0]
    out["big"] = run(x)
    out["small"] = {f"{b}x{k}": run(draw(b, 3, k)) for b, k in ((1, 1), (3, 1), (1, 3))}
    return out


@judge("q5_sgns_loss")
def loss_matches(got, ref, ctx):
    case = "B = {}, d = {}, K = {}".format(*ref["case"])
    main, big = value(got, "main", {}), value(got, "big", {})
    checks = [
        close(
            main,
            ref["main"],
            "loss",
            "the SGNS loss (mean over pairs, sum over negatives)",
            rtol=1e-4,
            atol=1e-5,
            case=case,
            weight=3,
            rule="value",
        ),
        *tagged(
            "grads",
            same_tensors(
                main,
                ref["main"],
                "grads",
                "its gradients",
                names=["centre", "context", "negatives"],
                case=case,
                rtol=1e-3,
                atol=1e-5,
                weight=2,
            ),
        ),
        close(
            big,
            ref["big"],
            "loss",
            "scores of ±1000",
            rtol=1e-4,
            atol=1e-4,
            case="B = 2, d = 3, K = 2, pair 0 with scores of about ±1000 (use F.logsigmoid)",
            rule="stable",
        ),
    ]
    small = value(got, "small", {})
    for name, r in ref["small"].items():
        b, k = name.split("x")
        mine = small.get(name, {}) if isinstance(small, dict) else {}
        checks += [
            close(
                mine,
                r,
                "loss",
                f"B = {b}, K = {k}",
                rtol=1e-4,
                atol=1e-5,
                case=f"B = {b}, d = 3, K = {k}",
                rule="shapes",
            ),
            check(
                value(mine, "dim") == 0,
                f"a 0-d tensor for B = {b}, K = {k}",
                f"B = {b}, K = {k}: your loss has {value(mine, 'dim')} dimensions, expected a 0-d tensor",
                0.5,
                rule="shapes",
            ),
        ]
    return checks


# ---------------------------------------------------------------- q6


@probe("q6_sgns_gradient")
def gradients_of_random_embeddings(ns, rng):
    import torch

    def draw(b, d, k):
        return [torch.tensor(rng.normal(size=s), dtype=torch.float64) for s in ((b, d), (b, d), (b, k, d))]

    def run(x):
        g = ns["sgns_gradient"](*x)
        return {"g": [t.detach() for t in g], "kinds": [kind(t) for t in g]}

    b, d, k = (int(rng.integers(*r)) for r in ((3, 8), (2, 6), (2, 5)))
    x = draw(b, d, k)
    out = {"case": [b, d, k], "main": run(x), "alone": run([t[:1].clone() for t in x])}
    out["small"] = {f"{b}x{k}": run(draw(b, 3, k)) for b, k in ((1, 1), (3, 1))}
    try:
        with torch.inference_mode():  # autograd records nothing here: only a closed form works
            y = [t.clone() for t in x]
            g = ns["sgns_gradient"](*y)
            out["inference"] = [t.clone() for t in g]
    except Exception as exc:  # the student's autograd call: reported, not fatal
        out["inference_error"] = f"{type(exc).__name__}: {str(exc)[:120]}"
    return out


@judge("q6_sgns_gradient")
def gradients_match(got, ref, ctx):
    import numpy as np

    case = "B = {}, d = {}, K = {}".format(*ref["case"])
    main = value(got, "main", {})
    mine = list(value(main, "g", [])) + [None] * 3
    checks = []
    for i, (rule, what) in enumerate((("centre", "∂ℓ/∂v_c"), ("context", "∂ℓ/∂u_o"), ("negatives", "∂ℓ/∂u_k"))):

        def row(j, i=i):
            return f"pair {j[0]}" + (f", noise word {j[1]}" if i == 2 else "") + f", coordinate {j[-1]}"

        checks.append(
            close(
                {"g": mine[i]},
                {"g": ref["main"]["g"][i]},
                "g",
                what,
                rtol=1e-6,
                atol=1e-9,
                case=case,
                describe=row,
                weight=2,
                rule=rule,
            )
        )
    alone = list(value(value(got, "alone", {}), "g", [])) + [None] * 3
    try:
        same = all(
            np.allclose(np.asarray(alone[i], dtype=float), np.asarray(mine[i], dtype=float)[:1], rtol=1e-6, atol=1e-9)
            for i in range(3)
        )
    except (TypeError, ValueError):
        same = False
    checks.append(
        check(
            same,
            "each row is its own pair's gradient",
            f"{case}: pair 0's gradients changed when the other {ref['case'][0] - 1} pairs joined it (alone vs in "
            "the batch): a row is the gradient of ℓ_b, not of the batch mean (no 1/B)",
            rule="per_pair",
        )
    )
    small = value(got, "small", {})
    for name, r in ref["small"].items():
        b, k = name.split("x")
        m = small.get(name, {}) if isinstance(small, dict) else {}
        checks.append(
            check(
                value(m, "kinds") == r["kinds"]
                and all(
                    np.allclose(np.asarray(a, float), np.asarray(w, float), rtol=1e-6, atol=1e-9)
                    for a, w in zip(value(m, "g"), r["g"])
                ),
                f"B = {b}, K = {k}",
                f"B = {b}, d = 3, K = {k}: you returned {value(m, 'kinds')}; expected {r['kinds']} with the "
                "reference's values",
                rule="shapes",
            )
        )
    err = value(got, "inference_error")
    inf = list(value(got, "inference", [])) + [None] * 3
    try:
        closed = err is None and all(
            np.allclose(np.asarray(inf[i], float), np.asarray(ref["main"]["g"][i], float), rtol=1e-6, atol=1e-9)
            for i in range(3)
        )
    except (TypeError, ValueError):
        closed = False
    checks.append(
        check(
            closed,
            "computed in closed form (works under torch.inference_mode())",
            f"{case}, called inside torch.inference_mode(): "
            + (err or "the gradients differ from the reference's")
            + " — write the gradients from your derivation, not with autograd",
            rule="closed_form",
        )
    )
    return checks


# ---------------------------------------------------------------- q7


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


@kernel
class RowSpy:
    """An optimizer stand-in: at every step, which rows of each table have a gradient, and the gradients of
    the first two steps."""

    def __init__(self, inner, model):
        self.__dict__.update(inner=inner, model=model, rows=[], first=[])

    def zero_grad(self, set_to_none=True):
        self.inner.zero_grad(set_to_none=set_to_none)

    def step(self, closure=None):
        import torch

        tables = (self.model.centre.weight, self.model.context.weight)
        grads = [t.grad if t.grad is not None else torch.zeros_like(t) for t in tables]
        if len(self.rows) < 200:
            self.rows.append([torch.nonzero(g.detach().abs().sum(1)).flatten().tolist() for g in grads])
        if len(self.first) < 2:
            self.first.append([g.detach().clone() for g in grads])
        return self.inner.step()

    def __getattr__(self, name):
        return getattr(self.__dict__["inner"], name)


@probe("q7_train_sgns", uses=["q4_negative_sampler", "q5_sgns_loss"])
def trains_small_problem(ns, rng):
    import numpy as np
    import torch

    from labkit import w2v
    from labkit.w2v import SkipGram, W2VConfig

    v = int(rng.integers(8, 14))
    bs = int(rng.integers(6, 11))
    n = bs * int(rng.integers(3, 5)) + int(rng.integers(1, bs))  # never a multiple: the last batch is smaller
    seed = int(rng.integers(1 << 30))
    pairs = rng.integers(0, v, size=(n, 2))
    counts = rng.integers(1, 50, size=v)
    cfg = W2VConfig(epochs=2, batch_size=bs, negatives=3, lr=0.05, shuffle_seed=seed % 1000)
    epochs = w2v.minibatches(pairs, bs, 2, seed=seed % 1000)

    def fresh():  # word2vec.c's zero context table would leave the first steps' centre gradients at 0
        model = SkipGram(v, 4, seed=seed)
        torch.nn.init.normal_(model.context.weight, generator=torch.Generator().manual_seed(seed))
        return model, SpySampler(ns["NegativeSampler"], counts, seed)

    def tables(model):
        return {k: t.detach().clone() for k, t in model.state_dict().items()}

    def negatives_shape(a):
        return list(getattr(a.get("negatives"), "shape", []))

    model, sampler = fresh()
    with optimizer_lrs(torch.optim.Adam, model.parameters()) as lrs:
        losses = ns["train_sgns"](model, [list(e) for e in epochs], sampler, cfg, progress=False)
    out = {
        "losses": np.asarray(losses, dtype=np.float64),
        "adam": tables(model),
        "adam_lrs": sorted(set(lrs)),
        "adam_steps": len(lrs),
        "case": [v, n, bs],
        "centres": [[b[:, 0].tolist() for b in e] for e in epochs],
    }
    model, sampler = fresh()
    spy = OptimizerSpy(torch.optim.SGD(model.parameters(), lr=0.5), model.parameters())
    rows = RowSpy(spy, model)
    with Recorder(ns, {"sgns_loss": negatives_shape}) as rec:
        ns["train_sgns"](model, [list(e) for e in epochs], sampler, cfg, optimizer=rows, progress=False)
    return {
        **out,
        **spy.evidence(),
        "sgd": tables(model),
        "sampled": sampler.calls,
        "seen": rec.calls["sgns_loss"],
        "rows": rows.rows,
        "first": rows.first,
    }


def epoch(i):
    return f"epoch {i[0]}"


def first_step_gradients(first, ref_first, case):
    """The gradients of both tables at the first two steps against the reference's: which table gets one."""
    return all_of(
        [
            same_tensors(
                {"g": f},
                {"g": r},
                "g",
                f"the gradients at step {i + 1}",
                names=["centre", "context"],
                case=case,
                rtol=1e-4,
                atol=1e-6,
                suffix=" — v gets its gradient through the centres, u through the contexts and noise words",
            )
            for i, (f, r) in enumerate(zip(first + [{}] * 2, ref_first))
        ],
        "the gradients reach both tables",
    )


@judge("q7_train_sgns")
def trains_like_the_card(got, ref, ctx):
    v, n, bs = ref["case"]
    adam = f"{v} words, {n} pairs, batch size {bs}, K = 3, 2 epochs, Adam (the default, cfg.lr = 0.05)"
    sgd = f"{v} words, {n} pairs, batch size {bs}, K = 3, 2 epochs, SGD(lr = 0.5) passed as optimizer"
    steps = value(got, "steps")
    sampled = value(got, "sampled")
    rows = value(got, "rows", []) or []
    want_rows = [[sorted(set(c)) for c in e] for e in ref["centres"]]
    want_rows = [r for e in want_rows for r in e]
    got_rows = [r[0] if isinstance(r, (list, tuple)) and r else None for r in rows]
    first = list(value(got, "first", []) or [])
    first = [dict(zip(("centre", "context"), f)) for f in first if isinstance(f, (list, tuple))]
    ref_first = [dict(zip(("centre", "context"), f)) for f in ref["first"]]
    return [
        check(
            steps == ref["steps"] and got_rows == want_rows,
            "one step per mini-batch, in the order given",
            f"{sgd}: {steps} steps (expected {ref['steps']}); the centre rows with a gradient at each step: "
            f"{first_difference(got_rows, want_rows, 'step')} — one step per batch of every epoch, in order",
            2,
            rule="batches",
        ),
        check(
            sampled == ref["sampled"] and value(got, "seen") == ref["seen"],
            "negatives from the sampler given, (batch size, K) per batch",
            f"{sgd}: you asked the sampler for {listing(sampled or [], 4)} (n, k), expected "
            f"{listing(ref['sampled'], 4)}; sgns_loss saw negatives of shapes {listing(value(got, 'seen') or [], 3)}, "
            f"expected {listing(ref['seen'], 3)}",
            rule="noise",
        ),
        *tagged(
            "loss",
            same_tensors(
                got,
                ref,
                "sgd",
                "the tables trained with the optimizer passed in",
                case=sgd,
                rtol=1e-3,
                atol=1e-5,
                weight=2,
            ),
        ),
        *tagged("tables", first_step_gradients(first, ref_first, sgd)),
        check(
            value(got, "unzeroed") == 0,
            "gradients zeroed before each step",
            f"{sgd}: {value(got, 'unzeroed')} steps used gradients accumulated over earlier batches",
            rule="fresh",
        ),
        *tagged(
            "default",
            same_tensors(
                got, ref, "adam", "the tables trained by the default Adam", case=adam, rtol=1e-3, atol=1e-5, weight=2
            ),
        ),
        check(
            value(got, "adam_lrs") == ref["adam_lrs"] and value(got, "adam_steps") == ref["adam_steps"],
            "the default: Adam at cfg.lr",
            f"{adam}: your Adam took {value(got, 'adam_steps')} steps at learning rates {value(got, 'adam_lrs')}; "
            f"expected {ref['adam_steps']} at {ref['adam_lrs']} (Adam over model.parameters(), lr = cfg.lr)",
            0.5,
            rule="default",
        ),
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
            rule="losses",
        ),
    ]


# ---------------------------------------------------------------- q8


@probe("q8_nearest")
def neighbours_of_random_vectors(ns, rng):
    import torch

    E = scaled_vectors(rng, 20, 5)
    k = int(rng.integers(2, 5))
    q = torch.tensor(rng.choice(20, size=4, replace=False))
    ids, sims = ns["nearest"](E, q, k)
    out = {"ids": ids, "sims": sims, "q": q, "k": k}
    zero = int(rng.choice([i for i in range(20) if i not in q.tolist()]))  # never a query: no all-tied row
    Z = E.clone()
    Z[zero] = 0.0
    out["zero_ids"], out["zero_sims"] = ns["nearest"](Z, q, 19)
    out["zero"] = zero
    one_ids, one_sims = ns["nearest"](E, q[:1], 1)
    out["one"] = [kind(one_ids), kind(one_sims)]
    out["one_ids"] = one_ids
    return out


@judge("q8_nearest")
def neighbours_match(got, ref, ctx):
    import numpy as np

    case = f"20 vectors of lengths 0.1–30, queries {ref['q'].tolist()}, k = {ref['k']}"

    def query(i):
        return f"query {ref['q'][i[0]]}, rank {i[1] + 1}"

    ids = np.asarray(value(got, "ids", []))
    itself = (
        ids.ndim == 2 and len(ids) == len(ref["q"]) and any(q in row for q, row in zip(ref["q"].tolist(), ids.tolist()))
    )
    zcase = f"{case} but k = 19, word {ref['zero']}'s vector all zeros (clamp the norms: its similarity is 0)"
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
            rule="cosine",
        ),
        close(
            got,
            ref,
            "sims",
            "their cosine similarities, best first",
            rtol=1e-4,
            atol=1e-5,
            case=case,
            describe=query,
            rule="ranking",
        ),
        check(not itself, "never the query itself", f"{case}: a query is among its own neighbours", rule="not_itself"),
        close(
            {"z": value(got, "zero_ids")},
            {"z": ref["zero_ids"]},
            "z",
            "a zero vector among the words",
            rtol=0,
            atol=0,
            case=zcase,
            describe=query,
            rule="zero",
        ),
        close(
            {"z": value(got, "zero_sims")},
            {"z": ref["zero_sims"]},
            "z",
            "a zero vector's similarity is 0",
            rtol=1e-4,
            atol=1e-5,
            case=zcase,
            describe=query,
            rule="zero",
        ),
        check(
            value(got, "one") == ref["one"] and np.array_equal(np.asarray(value(got, "one_ids", [])), ref["one_ids"]),
            "(Q, k) tensors for Q = 1, k = 1",
            f"nearest(E, one query, k = 1): you returned {value(got, 'one')}, expected {ref['one']} with the "
            "reference's neighbour",
            0.5,
            rule="shape",
        ),
    ]


# ---------------------------------------------------------------- q9


@probe("q9_analogy")
def analogies_on_random_vectors(ns, rng):
    import torch

    E = scaled_vectors(rng, 25, 6)
    k = int(rng.integers(2, 4))
    a, b, c = (torch.tensor(rng.integers(0, 25, size=6)) for _ in range(3))
    a[0] = c[0]  # a question with a repeated word
    U = E / E.norm(dim=1, keepdim=True)
    one = ns["analogy"](E, a[:1], b[:1], c[:1], 1)
    return {
        "ids": ns["analogy"](E, a, b, c, k),
        "unit_ids": ns["analogy"](U, a, b, c, k),
        "abc": torch.stack([a, b, c], 1),
        "k": k,
        "one": kind(one),
        "one_ids": one,
    }


@judge("q9_analogy")
def analogies_match(got, ref, ctx):
    import numpy as np

    abc = ref["abc"]
    case = f"questions (a, b, c) {listing([tuple(r) for r in abc.tolist()])}, k = {ref['k']}"

    def question(i):
        return f"question {i[0]} {tuple(abc[i[0]].tolist())}, rank {i[1] + 1}"

    def has_query(key):
        ids = np.asarray(value(got, key, []))
        return ids.shape != ref[key].shape or any(set(r) & set(q) for r, q in zip(ids.tolist(), abc.tolist()))

    return [
        close(
            got,
            ref,
            "ids",
            "the answers on vectors of different lengths",
            rtol=0,
            atol=0,
            case=f"25 vectors of lengths 0.1–30, {case}",
            describe=question,
            weight=2,
            rule="unit",
        ),
        close(
            got,
            ref,
            "unit_ids",
            "the answers: cosine with x̂_b − x̂_a + x̂_c",
            rtol=0,
            atol=0,
            case=f"25 unit vectors, {case}",
            describe=question,
            weight=2,
            rule="target",
        ),
        check(
            not has_query("ids") and not has_query("unit_ids"),
            "no answer is a query word",
            f"{case}: an answer is one of its question's a, b, c",
            rule="exclude",
        ),
        check(
            value(got, "one") == ref["one"] and np.array_equal(np.asarray(value(got, "one_ids", [])), ref["one_ids"]),
            "an int64 (Q, k) tensor for Q = 1, k = 1",
            f"analogy of one question, k = 1: you returned a {value(got, 'one')}, expected a {ref['one']} with the "
            "reference's answer",
            0.5,
            rule="shape",
        ),
    ]
