"""Lesson 06's provided code (labkit.w2v): the toy corpus, the mini-batches, the bundled evaluation data."""

import numpy as np
import torch

from labkit import w2v


def test_toy_sentences_have_eight_words_one_noun_and_its_features():
    for sentence in w2v.toy_corpus(200, seed=1):
        assert len(sentence) == 8
        nouns = [w for w in sentence if w in w2v.core.TOY_NOUNS.values()]
        assert len(nouns) == 1
        key = next(k for k, n in w2v.core.TOY_NOUNS.items() if n == nouns[0])
        for feature in key:
            assert sum(w in w2v.core.TOY_FEATURES[feature] for w in sentence) == 2


def test_minibatches_hold_every_pair_once_per_epoch_in_a_seeded_order():
    pairs = np.arange(46).reshape(23, 2)
    epochs = w2v.minibatches(pairs, 5, 3, seed=4)
    assert len(epochs) == 3
    for batches in epochs:
        assert [len(b) for b in batches] == [5, 5, 5, 5, 3]
        assert all(b.dtype == torch.int64 and b.shape[1] == 2 for b in batches)
        rows = torch.cat(batches)
        assert sorted(rows[:, 0].tolist()) == pairs[:, 0].tolist() and (rows[:, 1] == rows[:, 0] + 1).all()
    assert not torch.equal(torch.cat(epochs[0]), torch.cat(epochs[1]))  # a fresh order every epoch
    again = w2v.minibatches(pairs, 5, 3, seed=4)
    assert all(torch.equal(a, b) for e, f in zip(epochs, again) for a, b in zip(e, f))


def test_word_similarity_pairs_are_read_from_gensims_test_data():
    rows = w2v.word_similarity_pairs()
    assert len(rows) > 300 and all(a != b and 0 <= s <= 10 for a, b, s in rows)
    assert w2v.word_similarity_pairs({"tiger", "cat"}) == [("tiger", "cat", 7.35)]
