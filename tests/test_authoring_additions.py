"""The kit's readers that never raise, loop-step tables, same_tensors' suffix, the kernel-side keep / hooked /
torch helpers (run from the spies file's text, as in a kernel), and lesson 03's known maze policies."""

import numpy as np
import torch

from labkit.grader.authoring import list_or, number_or, same_tensors, table_checks
from labkit.grader.judging.hidden_tests import KIT_KERNEL
from labkit.maze import MAZE_7X7, random_maze, shortest_path_table
from labkit_hidden.maze_cases import known_policies, perturbed_table


def kernel_scope():
    ns = {}
    exec(compile(KIT_KERNEL, "spies", "exec"), ns)  # as it travels into the kernel
    return ns


def test_readers_return_their_default():
    f = {"steps": 3, "flag": True, "name": "x", "syncs": [1, 2], "bad": (1, 2)}
    assert [number_or(f, "steps"), number_or(f, "flag"), number_or(f, "name", -1), number_or([], "steps")] == [
        3,
        0,
        -1,
        0,
    ]
    assert list_or(f, "syncs") == [1, 2] and list_or(f, "bad") == [] and list_or(None, "syncs", [0]) == [0]


def test_table_checks_fail_the_named_steps_in_table_order():
    table = {"sync": ("target synced", 2, True), "stop": ("stops when solved", 1, False)}
    a, b = table_checks(table, {"stop": "stopped after 40, solved at 20"}, prefix="maze 1: ")
    assert (a.passed, a.weight, a.central) == (True, 2, True)
    assert (b.passed, b.message, b.weight, b.central) == (False, "maze 1: stopped after 40, solved at 20", 1, False)


def test_same_tensors_appends_the_suffix_to_a_failure_only():
    ref = {"t": [np.zeros((2, 2)), np.ones(3)]}
    bad = same_tensors(
        {"t": [np.zeros((2, 2)), np.array([1, 5.0, 1])]},
        ref,
        "t",
        "p",
        names=["W", "b"],
        case="one step",
        suffix=" — a hint",
    )
    assert not bad.passed and bad.message.endswith(" — a hint") and "b[1]" in bad.message
    assert same_tensors(ref, ref, "t", "p", suffix=" — a hint").message == ""
    assert same_tensors({"t": [1]}, ref, "t", "p", suffix="!").message.endswith("!")


def test_keep_and_hooked_in_a_kernel_scope():
    k = kernel_scope()
    seen = []
    for v in [1, 1, 2, 3, 4]:
        k["keep"](seen, v, 3)
    assert seen == [1, 2, 3]
    calls = []

    class Memory:
        def __init__(self, capacity):
            self.capacity, self.items = capacity, []

        def remember(self, x):
            self.items.append(x)
            return len(self.items)

    Spied = k["hooked"](
        Memory,
        __init__=lambda self, call, capacity: calls.append(("init", capacity)) or call(capacity),
        remember=lambda self, call, x: calls.append(("remember", x)) or call(x) * 10,
    )
    m = Spied(capacity=4)
    assert isinstance(m, Memory) and Spied.__name__ == "Memory" and m.remember("a") == 10 and m.items == ["a"]
    assert calls == [("init", 4), ("remember", "a")]


def test_torch_helpers_in_a_kernel_scope():
    k, rng = kernel_scope(), np.random.default_rng(0)
    net = k["sequential_with"](torch.nn.Linear(3, 2), torch.nn.BatchNorm1d(2), params=lambda s: np.full(s, 0.5))
    assert all(torch.all(p == 0.5) for p in net.parameters())
    k["draw_weights"](net, rng)
    state = k["float_state"](net)  # weight, bias, BN weight, bias, running mean, running var (not num_batches)
    assert len(state) == 6 and all(t.dtype == torch.float64 for t in state) and bool((state[5] >= 0.5).all())


def test_known_policies_win_lose_as_documented():
    for maze in (MAZE_7X7, random_maze(5, 6, seed=3)):
        table = shortest_path_table(maze)
        t = perturbed_table(table, maze, np.random.default_rng(1))
        changed = np.argwhere((t != table).any(axis=-1))
        assert 1 <= len(changed) <= 4 and all(maze[r, c] == 1 for r, c in changed)
        nets = known_policies(maze, np.random.default_rng(2))
        assert list(nets) == ["shortest", "perturbed0", "perturbed1", "perturbed2", "network"]
        again = known_policies(maze, np.random.default_rng(2))
        obs = torch.rand(4, maze.size)
        assert torch.equal(nets["network"](obs), again["network"](obs))  # drawn from rng alone


def test_step_checks_want_python_floats_then_each_network():
    from labkit.grader.authoring import step_checks

    ref = {"loss": [0.5, 0.25], "net": [np.zeros(2)]}
    nets = [("net", "net after the step", 2, " — a hint")]
    ok = step_checks(ref, ref, "two calls", ("the loss", 1, True), ["W"], nets)
    assert [c.passed for c in ok] == [True, True] and (ok[1].weight, ok[1].central) == (2, True)
    bad = step_checks(
        {"loss": [np.float32(0.5), 0.25], "net": [np.ones(2)]}, ref, "two calls", ("the loss", 1, True), ["W"], nets
    )
    assert not bad[0].passed and "expected Python float(s)" in bad[0].message and bad[0].weight == 1
    assert not bad[1].passed and bad[1].message.endswith(" — a hint") and "W[0]" in bad[1].message


def test_sample_mazes_start_with_the_report_maze_and_are_labelled():
    from labkit_hidden.maze_cases import maze_label, sample_mazes

    a, b = sample_mazes(np.random.default_rng(3), 2, 4, 9), sample_mazes(np.random.default_rng(3), 2, 4, 9)
    assert np.array_equal(a[0], MAZE_7X7) and len(a) == 3 and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert maze_label(a[0], 0) == "the report's 7x7 maze"
    assert maze_label(a[1], 1) == f"maze 2 (a random {a[1].shape[0]}x{a[1].shape[1]} maze)"
