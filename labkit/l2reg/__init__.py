"""Lesson 01 (L2 regularization): data and the stacked model (``core``), figures (``plots``).

Every lesson's helpers share one layout: a package named for its domain, whose ``__init__`` re-exports
the public names; ``plots`` holds the figures. Imports nothing from the grader.
"""

from labkit.l2reg.core import *
from labkit.l2reg.core import _glorot_uniform
from labkit.l2reg.plots import plot_costs, plot_dataset, plot_decision_regions, results_table_html
