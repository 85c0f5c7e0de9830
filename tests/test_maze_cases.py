"""labkit_hidden.maze_cases / audit / audit_draws: the cases lesson 03's grader draws and the judge-side audits of its
evidence, on small hand-made inputs whose verdict is known (the course run grades them on real notebooks)."""

from __future__ import annotations

import numpy as np
import torch

from labkit.maze import MAZE_7X7, MazeVectorEnv
from labkit_hidden.maze_audit import ablation_problems, loop_problems, network_problem
from labkit_hidden.maze_cases import TRAINING, ablation_config, far_start, memory_stream, training_runs
from labkit_hidden.maze_draws import memory_checks


class Ring:
    """A replay memory kept the card's way (overwrite the oldest, sample without replacement with torch)."""

    def __init__(self, capacity, obs_size, restart_at_zero=False):
        self.capacity, self.n, self.at, self.restart = capacity, 0, 0, restart_at_zero
        self.data = [
            torch.zeros(capacity, obs_size),
            torch.zeros(capacity, dtype=torch.int64),
            torch.zeros(capacity),
            torch.zeros(capacity, obs_size),
            torch.zeros(capacity),
        ]

    def remember(self, *fields):
        fields = [torch.as_tensor(np.asarray(f)) for f in fields]
        for i in range(len(fields[0])):
            for store, f in zip(self.data, fields):
                store[self.at] = f[i].to(store.dtype)
            self.at, self.n = (self.at + 1) % self.capacity, min(self.n + 1, self.capacity)
        if self.restart and self.n == self.capacity:
            self.at = 0  # the bug: after a chunk that filled it, writing restarts at slot 0

    def __len__(self):
        return self.n

    def sample(self, k=50):
        idx = torch.randperm(self.n)[: min(k, self.n)]
        return tuple(store[idx] for store in self.data)


def _judged(memory_cls, seed=3):
    got = memory_stream(memory_cls, np.random.default_rng(seed))
    ref = memory_stream(Ring, np.random.default_rng(seed))

    def as_np(d):
        return {
            k: (v.numpy() if torch.is_tensor(v) else [x.numpy() for x in v] if k == "same_seed" else v)
            for k, v in d.items()
        }

    return {c.what: c.passed for c in memory_checks(as_np(got), as_np(ref))}


def test_memory_audit_passes_a_ring_buffer_and_catches_a_restart_at_slot_0():
    assert all(_judged(Ring).values()), _judged(Ring)
    broken = _judged(lambda capacity, obs_size: Ring(capacity, obs_size, restart_at_zero=True))
    assert not broken["after a chunk that runs past the end, the memory holds exactly the newest `capacity`"], broken


def test_far_start_puts_every_rat_two_moves_from_the_cheese():
    seed = far_start(np.random.default_rng(0), MAZE_7X7, 4)
    rats = MazeVectorEnv(4, MAZE_7X7)
    rats.reset(seed=seed)
    assert (np.abs(rats.agent - (np.array(rats.grid.shape) - 1)).sum(axis=1) >= 2).all()


def _facts(U=40, C=10, E=20, steps=20, n_rats=32, n_cells=30):
    return {
        "updates": U,
        "n_syncs": U // C - 1 + (U % C > 0),
        "sync_equal": U // C - 1 + (U % C > 0),
        "same_object": 0,
        "syncs": list(range(C, U, C)),
        "batch_max": 256,
        "gammas": [0.95],
        "eps_calls": steps,
        "eps_rows": steps * n_rats,
        "epsilons": [0.1],
        "steps": steps,
        "followed": steps,
        "per_step": [2],
        "wins_stored": 5,
        "wins_final": 5,
        "checks": list(range(E, U + 1, E)),
        "at_checks": [[3, 1, 1 / 3], [9, 4, 4 / 9]],
        "solved_at": U,
        "capacities": [[32 * n_cells, n_cells]],
        "games": 9,
        "won": 4,
    }


def test_loop_audit_finds_nothing_in_a_run_that_follows_the_card_and_names_the_broken_step():
    cfg, h = (
        dict(TRAINING),
        {
            "updates": 40,
            "solved": True,
            "rows": [20.0, 40.0],
            "games": [3.0, 9.0],
            "wins": [1.0, 4.0],
            "win_rate": [1 / 3, 0.5],
        },
    )  # within one of the last 15 games
    assert loop_problems(_facts(), h, cfg, 30) == {}
    never = loop_problems(_facts(), dict(h, win_rate=[0.0, 0.0]), cfg, 30)  # a window that is never filled
    assert set(never) == {"history"} and "the share won of the last 15 finished games" in never["history"]
    late = dict(_facts(), syncs=[10, 25, 30])
    assert set(loop_problems(late, h, cfg, 30)) == {"sync"}
    assert "refreshed every 10 steps" in loop_problems(late, h, cfg, 30)["sync"]
    assert set(loop_problems(_facts(), dict(h, games=[3.0, 8.0]), cfg, 30)) == {"history"}
    assert network_problem([False, [[128, 30]]], 128, 30, False) == ""
    assert "raw_input = None" in network_problem("junk", 128, 30, False)


def test_ablation_audit_expects_q_net_as_its_own_target_and_a_memory_of_one_step():
    cfg = ablation_config(training_runs(np.random.default_rng(0))[1][2])
    ok = {"same_object": 2, "updates": 2, "n_syncs": 0, "capacities": [[4, 49]], "games": 3}
    assert ablation_problems(ok, {}, [True, [[16, 49]]], cfg, 49) == {}
    bad = ablation_problems(dict(ok, same_object=0, capacities=[[1568, 49]]), {}, [False, [[16, 49]]], cfg, 49)
    assert set(bad) == {"sync", "memory", "network"}
