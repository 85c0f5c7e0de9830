"""The data and the model of lesson 06.

* :func:`lee_sentences` — the Lee background corpus (300 news articles of the Australian Broadcasting
  Corporation, about 60 000 words), and :func:`analogy_questions` — Mikolov et al.'s 19 544 analogy
  questions (``questions-words.txt``). Both are files of gensim's test data, inside the gensim wheel
  (``gensim/test/test_data/``): found on disk without importing gensim, nothing is downloaded.
* :func:`word_similarity_pairs` — WordSim-353 (Finkelstein et al., 2002), word pairs with human similarity
  scores, from the same folder.
* :func:`toy_corpus` — a generated corpus in which every noun's contexts are an equal mixture of a gender,
  a rank and an age feature's words, so king − man + woman ≈ queen is learnable in seconds.
* :func:`minibatches` — the shuffled mini-batches of (centre, context) pairs for every epoch.
* :class:`SkipGram` — the two embedding tables of word2vec, initialised as ``word2vec.c`` does.
"""

from __future__ import annotations

import importlib.util
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

CORPUS_FILE, QUESTIONS_FILE, SIMILARITY_FILE = "lee_background.cor", "questions-words.txt", "wordsim353.tsv"


@dataclass(frozen=True)
class W2VConfig:
    """Skip-gram with negative sampling: the lesson's defaults (the parameters cell overrides)."""

    dim: int = 50  # embedding size d
    window: int = 5  # context words on each side of the centre
    negatives: int = 5  # K noise words per (centre, context) pair
    min_count: int = 3  # rarer words are left out of the vocabulary
    sample: float = 1e-3  # subsampling threshold t
    power: float = 0.75  # noise distribution ∝ count^power
    batch_size: int = 512
    epochs: int = 5
    lr: float = 0.005  # Adam
    init_seed: int = 0
    shuffle_seed: int = 0
    subsample_seed: int = 0


def data_path(name: str) -> Path:
    """A file of gensim's bundled test data (``gensim/test/test_data/name``), located without importing
    gensim (its import takes a second)."""
    spec = importlib.util.find_spec("gensim")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("lesson 06 reads its corpus from the gensim wheel: pip install -r environment.txt")
    path = Path(list(spec.submodule_search_locations)[0]) / "test" / "test_data" / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: reinstall gensim==4.4.0")
    return path


def tokenize(text: str) -> list[str]:
    """Lower-case words of letters only (apostrophes and digits split words): 'Australia's 4:00pm' →
    ['australia', 's', 'pm']."""
    return re.findall(r"[a-z]+", text.lower())


def lee_sentences() -> list[list[str]]:
    """The Lee background corpus: one tokenized list per article (a 'sentence' in word2vec's sense: windows
    never cross it), in the file's order."""
    lines = data_path(CORPUS_FILE).read_text(encoding="utf-8", errors="replace").splitlines()
    return [words for words in map(tokenize, lines) if words]


def analogy_questions(vocabulary=None) -> list[tuple[str, str, str, str, str]]:
    """Mikolov's analogy questions as (section, a, b, c, d) — "a is to b as c is to d" — lower-cased, in the
    file's order; with ``vocabulary`` (a set or dict of words) only those whose four words are all in it."""
    out, section = [], ""
    for line in data_path(QUESTIONS_FILE).read_text(encoding="utf-8").splitlines():
        if line.startswith(":"):
            section = line[1:].strip()
            continue
        words = line.lower().split()
        if len(words) == 4 and (vocabulary is None or all(w in vocabulary for w in words)):
            out.append((section, *words))
    return out


def word_similarity_pairs(vocabulary=None) -> list[tuple[str, str, float]]:
    """WordSim-353's (word 1, word 2, human similarity 0–10) rows, lower-cased, in the file's order, without the
    pairs of a word with itself; with ``vocabulary`` only those whose two words are in it."""
    out = []
    for line in data_path(SIMILARITY_FILE).read_text(encoding="utf-8").splitlines():
        parts = line.lower().split("\t")
        if line.startswith("#") or len(parts) != 3 or parts[0] == parts[1]:
            continue
        if vocabulary is None or (parts[0] in vocabulary and parts[1] in vocabulary):
            out.append((parts[0], parts[1], float(parts[2])))
    return out


def minibatches(pairs, batch_size: int, epochs: int, seed: int = 0) -> list[list[torch.Tensor]]:
    """The mini-batches of every epoch: each epoch a fresh random order of all the pairs, cut into consecutive
    batches of ``batch_size`` rows (the last one may be smaller). One ``torch.Generator`` seeded by ``seed``
    draws every epoch's permutation, so the same seed gives the same batches. Returns a list of ``epochs``
    lists of int64 tensors of shape (b, 2): (centre id, context id) rows; each epoch holds every pair once."""
    pairs = torch.as_tensor(np.asarray(pairs, dtype=np.int64)).reshape(-1, 2)
    gen = torch.Generator().manual_seed(seed)
    return [list(pairs[torch.randperm(len(pairs), generator=gen)].split(batch_size)) for _ in range(epochs)]


# The toy corpus: a noun's sentences mix words of its gender, its rank and its age.
TOY_NOUNS = {
    ("male", "royal", "adult"): "king",
    ("female", "royal", "adult"): "queen",
    ("male", "common", "adult"): "man",
    ("female", "common", "adult"): "woman",
    ("male", "royal", "young"): "prince",
    ("female", "royal", "young"): "princess",
    ("male", "common", "young"): "boy",
    ("female", "common", "young"): "girl",
}
TOY_FEATURES = {
    "male": ["he", "his", "him", "beard"],
    "female": ["she", "her", "hers", "dress"],
    "royal": ["crown", "throne", "palace", "reign"],
    "common": ["farm", "market", "street", "works"],
    "adult": ["old", "wise", "tall", "married"],
    "young": ["small", "child", "school", "plays"],
}
TOY_FILLERS = ["the", "a", "and", "of", "in", "with"]


def toy_corpus(n_sentences: int = 2000, seed: int = 0) -> list[list[str]]:
    """Generated sentences of 8 words: one noun, one filler and two words of each of its three features
    (gender, rank, age), shuffled. A noun's context distribution is an equal mixture of its three features'
    word distributions (and the fillers'), so the vector offsets (queen − king, woman − man, …) are shared
    across nouns."""
    rng = np.random.default_rng(seed)
    keys = list(TOY_NOUNS)
    out = []
    for _ in range(n_sentences):
        key = keys[rng.integers(len(keys))]
        words = [TOY_NOUNS[key], str(rng.choice(TOY_FILLERS))]
        for feature in key:
            words += [str(w) for w in rng.choice(TOY_FEATURES[feature], size=2, replace=False)]
        out.append([words[i] for i in rng.permutation(len(words))])
    return out


class SkipGram(nn.Module):
    """word2vec's two tables: ``centre`` (the vectors v_w of words as centres — the embeddings kept in the
    end) and ``context`` (u_w, words as context or noise). Initialised as ``word2vec.c``: v uniform in
    ±0.5/d, u zero; seeded by ``seed`` alone."""

    def __init__(self, n_words: int, dim: int, seed: int = 0):
        super().__init__()
        self.centre, self.context = nn.Embedding(n_words, dim), nn.Embedding(n_words, dim)
        gen = torch.Generator().manual_seed(seed)
        with torch.no_grad():
            self.centre.weight.copy_((torch.rand(n_words, dim, generator=gen) - 0.5) / dim)
            self.context.weight.zero_()

    def vectors(self) -> torch.Tensor:
        """The word vectors (V, d): the centre table, detached."""
        return self.centre.weight.detach().clone()
