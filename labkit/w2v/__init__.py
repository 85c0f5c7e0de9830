"""Lesson 06 (word2vec from scratch): the corpora and the model (``core``), the figures (``plots``).
Ships to students, so it holds no exercise solution; imports nothing from the grader."""

from labkit.w2v.core import (
    SkipGram,
    W2VConfig,
    analogy_questions,
    data_path,
    lee_sentences,
    minibatches,
    tokenize,
    toy_corpus,
    word_similarity_pairs,
)
from labkit.w2v.plots import plot_losses, plot_map, table_html
