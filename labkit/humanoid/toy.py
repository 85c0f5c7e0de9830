"""A 1-D toy of lesson 02's closed loop: an unstable system, an expert that stabilises it, a learner
that interpolates its data, kicks instead of pushes. Seconds to run; provided code (no exercise).

    x_{t+1} = A x_t + u_t + w_t,   w_t ~ N(0, NOISE²),   A = 1.2 (unstable alone: a tilt grows by 20 % a step)
    expert:  u*(x) = -K x,  K = 0.7  (closed loop x_{t+1} = 0.5 x_t)

A kick adds `kick` to x at step KICK_STEP (the push). A run *survives* while |x| < LIMIT for STEPS steps.
The learner is the simplest regression there is: linear interpolation between the labelled states it has
seen, held constant beyond the outermost ones (numpy's `interp`). Inside its data it is the expert;
outside it, it keeps the last action it knows, which cannot hold back a state that grows by A each step.
"""

from __future__ import annotations

import numpy as np

A, K, NOISE, LIMIT, STEPS, KICK_STEP = 1.2, 0.7, 0.05, 5.0, 40, 10


def expert(x):
    """The expert's action u*(x) = -K x (any array shape)."""
    return -K * np.asarray(x, float)


def fit(states, labels):
    """The learner of (state, label) pairs: u(x) = interpolation of the sorted pairs, constant beyond them."""
    order = np.argsort(states)
    xs, us = np.asarray(states, float)[order], np.asarray(labels, float)[order]
    return lambda x: np.interp(x, xs, us)


def rollout(policy, kick: float, rng: np.random.Generator):
    """States x_0 .. x_STEPS (x_0 = 0) with `policy` acting and a kick at KICK_STEP; stops early when
    |x| ≥ LIMIT (a fall). Returns the visited states (the ones the policy acted in) and survived."""
    x, visited = 0.0, []
    for t in range(STEPS):
        if t == KICK_STEP:
            x += kick
        visited.append(x)
        x = A * x + float(policy(x)) + rng.normal(0.0, NOISE)
        if abs(x) >= LIMIT:
            return np.array(visited), False
    return np.array(visited), True


def kicks(rng: np.random.Generator, n: int, low: float = 0.5, high: float = 2.5):
    """n kicks of random sign and magnitude uniform in [low, high] (the toy's pushes)."""
    return rng.choice([-1.0, 1.0], n) * rng.uniform(low, high, n)


def survival(policy, test_kicks, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    return float(np.mean([rollout(policy, k, rng)[1] for k in test_kicks]))


def bc_curve(n_demos, test_kicks, seed: int = 0, pushed: bool = False):
    """[(labels, survival)] of clones of 1..n_demos expert runs (clean: no kick; pushed: each kicked)."""
    rng = np.random.default_rng(seed)
    demo_kicks = kicks(rng, n_demos) if pushed else np.zeros(n_demos)
    states, out = [], []
    for k in demo_kicks:
        states.append(rollout(expert, k, rng)[0])
        xs = np.concatenate(states)
        out.append((len(xs), survival(fit(xs, expert(xs)), test_kicks, seed)))
    return out


def dagger_curve(rounds, test_kicks, seed: int = 0):
    """[(labels, survival)] of DAgger: round 0 one clean expert run; each round one learner run under a
    fresh kick, its states labelled by the expert, aggregated, refit."""
    rng = np.random.default_rng(seed)
    xs = rollout(expert, 0.0, rng)[0]
    policy = fit(xs, expert(xs))
    out = [(len(xs), survival(policy, test_kicks, seed))]
    for k in kicks(rng, rounds):
        visited = rollout(policy, k, rng)[0]  # the learner acts
        xs = np.concatenate([xs, visited])  # the expert labels every state: expert(xs) below
        policy = fit(xs, expert(xs))
        out.append((len(xs), survival(policy, test_kicks, seed)))
    return out


def example_runs(policies: dict, kick: float = 2.0, seed: int = 0) -> dict:
    """{name: visited states} of each policy under one kick (same noise for every policy)."""
    return {name: rollout(p, kick, np.random.default_rng(seed))[0] for name, p in policies.items()}
