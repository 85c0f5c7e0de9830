"""Lesson 03, section 7: the Atari-RAM demo runs with the pinned ale-py (its wheel ships the ROMs).

The solution's own cells (setup, parameters, the exercises the demo calls, the demo) run in a fresh
kernel with ATARI_STEPS = 700: 500 warm-up steps, then one atari_update every 4 steps."""

from __future__ import annotations

import re

import nbformat
import pytest
from conftest import REPO
from nbclient import NotebookClient

from labkit import contract

STEPS, WARMUP = 700, 500


def _demo_notebook():
    sol = contract.read(REPO / "solutions" / "03_maze_dqn.ipynb")
    demo = [c for c in sol.cells if c.cell_type == "code" and "ALE/Breakout" in c.source]
    assert len(demo) == 1, "the solution has one Atari demo cell"
    exercises = {e.name: sol.cells[e.index] for e in contract.exercises(sol)}
    cells = [c for c in sol.cells if c.cell_type == "code" and "labkit.setup(" in c.source][:1]
    cells += [c for c in sol.cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    cells.append(nbformat.v4.new_code_cell(f"ATARI_STEPS = {STEPS}"))
    cells += [
        exercises[q]
        for q in (
            "q1_replay_memory",
            "q2_td_target",
            "q3_epsilon_greedy",
            "q5_dqn_update",
            "q7_atari_qnet",
            "q8_atari_update",
        )
    ]
    nb = nbformat.v4.new_notebook(metadata=sol.metadata)
    nb.cells = [nbformat.v4.new_code_cell(c.source) for c in cells + demo]
    return nb


def test_ale_py_is_installed_with_the_breakout_rom():
    import ale_py  # pinned in environment.txt: no skip, a missing package is a failure
    import gymnasium as gym

    gym.register_envs(ale_py)
    env = gym.make("ALE/Breakout-v5", obs_type="ram")
    ram, _ = env.reset(seed=0)
    assert ram.shape == (128,) and ram.dtype.name == "uint8"


@pytest.mark.slow
def test_atari_demo_runs_a_few_hundred_steps(tmp_path):
    nb = _demo_notebook()
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "".join(o.get("text", "") for o in nb.cells[-1].get("outputs", []) if o.get("output_type") == "stream")
    assert "skipped" not in text, text
    found = re.search(r"(\d+) updates; returns of the (\d+) finished games: \[(.*?)\]", text)
    assert found, text
    assert int(found.group(1)) == len(range(WARMUP, STEPS, 4))  # one update every 4 steps after warm-up
    assert int(found.group(2)) >= 1 and re.search(r"random policy, \d+ games: mean return [\d.]+", text)
