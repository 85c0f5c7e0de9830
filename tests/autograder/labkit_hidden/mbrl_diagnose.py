"""Diagnoses of a run from the domain's own code: replay it under the true dynamics, in MuJoCo, in the maze or in
Pendulum-v1 and say what went wrong. Each returns ``(passed, why)``: ``why`` names the case and the value in the
lesson's terms (the grader prefixes the case). Plain domain code: nothing here plans, fits a model or implements an
exercise; the runs and the reference's figures are passed in.
"""

from __future__ import annotations

import numpy as np
import torch

from labkit.grader.judging.checks import within
from labkit.mbrl.core import (
    MUJOCO_TASK,
    PENDULUM,
    collect_random,
    evaluate,
    pendulum_dynamics,
    pendulum_reward,
    random_policy,
    rollout,
)


def _f32(x):
    return torch.as_tensor(x, dtype=torch.float32)


def _first(*conditions) -> tuple[bool, str]:
    problems = [msg for ok, msg in conditions if not ok]
    return not problems, (problems or [""])[0]


def state_name(states, i: int) -> str:
    """Pendulum state ``i`` of ``states`` (n, 3) in words: its index, θ and θ̇."""
    return f"state {i} (θ = {np.arctan2(states[i, 1], states[i, 0]):.2f} rad, θ̇ = {states[i, 2]:.2f} rad/s)"


def same_plans(actions, unreversed, states) -> tuple[bool, str]:
    """A planner's first actions on a batch of ``states`` and (``unreversed``) on the reversed batch, put back in order:
    the same, so a start's plan does not depend on the rest of the batch."""
    i = int(np.argmax(np.abs(actions - unreversed).ravel()))
    return np.allclose(actions, unreversed, atol=1e-4), (
        f"{state_name(states, i)}: first action {actions[i, 0]:.4g}, {unreversed[i, 0]:.4g} with the batch "
        "reversed: draw one (n_candidates, horizon, act_dim) tensor for all starts"
    )


def closed_loop(starts, executed, visited, ref_visited, ref_executed) -> tuple[bool, str]:
    """MPC from the pendulum ``starts``: do the ``visited`` states follow the true dynamics under the ``executed``
    actions, and is the return within 20% of the reference planner's run (``ref_visited``, ``ref_executed``)?"""
    from labkit_hidden.mbrl_replay import replay

    off, total = replay(starts, executed, visited)
    best = pendulum_reward(_f32(ref_visited), _f32(ref_executed)).numpy().sum(1).mean()
    passed = off is None and within(total.mean(), best - 0.2 * abs(best), scale=0.2 * abs(best), at_least=True)
    if off is not None:
        return passed, f"step {off}: your visited states do not follow the true dynamics under your actions"
    return passed, (
        f"your mean return {total.mean():.1f}, the reference planner's {best:.1f}: score candidates by the SUM of "
        "rewards"
    )


def loop_data(obs, act, nxt, n_random: int, seed: int, episode: int = 200) -> tuple[bool, str]:
    """An MBRL loop's data set on Pendulum-v1: ``collect_random(PENDULUM, n_random, seed)``, then real transitions from
    ``env.reset(seed=seed + 1_000_000)``, and after the k-th end of an episode (every ``episode`` steps) from
    ``env.reset(seed=seed + 1_000_000 + k)``; every stored next observation the env's step from the stored (obs,
    action)."""
    import gymnasium as gym

    random = collect_random(PENDULUM, n_random, seed)
    return _first(
        (
            np.allclose(obs[:n_random], random[0], atol=1e-6) and np.allclose(act[:n_random], random[1], atol=1e-6),
            "the first cfg.n_random transitions are not collect_random(mbrl.PENDULUM, cfg.n_random, seed)",
        ),
        (
            np.allclose(obs[n_random], gym.make(PENDULUM).reset(seed=seed + 1_000_000)[0], atol=1e-6),
            f"transition {n_random} does not start at env.reset(seed=seed + 1_000_000)",
        ),
        *(
            (
                np.allclose(
                    obs[n_random + k * episode], gym.make(PENDULUM).reset(seed=seed + 1_000_000 + k)[0], atol=1e-6
                ),
                f"your env's episodes end after {episode} steps: transition {n_random + k * episode}, after "
                f"episode {k} ended, does not start at env.reset(seed=seed + 1_000_000 + {k})",
            )
            for k in range(1, (len(obs) - n_random - 1) // episode + 1)
        ),
        (
            np.allclose(pendulum_dynamics(_f32(obs), _f32(act)).numpy(), nxt, atol=1e-4),
            "some stored next observations are not the env's step from the stored (obs, action)",
        ),
    )


def feedback_executed(obs, act, n_random: int, gains) -> tuple[bool, str]:
    """After the random phase, every executed action is ``cases.loop_case``'s feedback planner's, clipped to [-2, 2]:
    clip(−k1 · sin θ − k2 · θ̇, −2, 2), and 2 where it returned 3.0 (planned steps 1, 1 + OUT_OF_BOX, …)."""
    from labkit_hidden.mbrl_cases import OUT_OF_BOX

    want = np.clip(-gains[0] * obs[n_random:, 1:2] - gains[1] * obs[n_random:, 2:3], -2, 2)
    want[::OUT_OF_BOX] = 2.0
    i = int(np.abs(act[n_random:] - want).argmax())
    return np.allclose(act[n_random:], want, atol=1e-4), (
        f"planned step {i + 1}: your action {act[n_random + i, 0]:.4g}, "
        f"the planner's {want[i, 0]:.4g}" + (" (it planned 3.0: clip to the action box)" if i % OUT_OF_BOX == 0 else "")
    )


def evaluated_after_refits(steps, plans, n_random: int, n: int) -> tuple[bool, str]:
    """``loop_case``'s run: the curve's ``steps`` are [n_random, n], and the planner calls of the evaluations
    (batches of 2 episodes; ``plans`` rows [batch, normalisations, fits]) saw the model after its first fit, then
    after the refit."""
    phases = [
        (p[1], p[2])
        for p in (plans if isinstance(plans, list) else [])
        if isinstance(p, list) and len(p) == 3 and p[0] == 2
    ]
    phases = [p for i, p in enumerate(phases) if not i or phases[i - 1] != p]
    return _first(
        (steps == [n_random, n], f"curve steps {steps}, expected {[n_random, n]}"),
        (
            phases == [(1, 1), (5, 5)],
            f"your evaluations saw a model with (normalisations, fits) {phases}; expected "
            "[(1, 1), (5, 5)]: evaluate after the first fit and after the refit",
        ),
    )


def renormalised(obs, act, nxt, rows, norms, fmt) -> tuple[bool, str]:
    """Are the recorded set_normalization statistics ``norms`` those of the first rows[j] transitions of D, with
    the card's eps (1e-6)? ``fmt`` formats an array for the message (the kit's)."""
    if len(norms) != len(rows):
        return False, f"set_normalization was called {len(norms)} time(s); expected 5: the first fit and 4 refits"
    for j, (stats, m) in enumerate(zip(norms, rows)):
        x = np.concatenate([obs[:m], act[:m]], 1)
        dx = nxt[:m] - obs[:m]
        expected = {
            "input_mean": x.mean(0),
            "input_std": x.std(0, ddof=1) + 1e-6,
            "delta_mean": dx.mean(0),
            "delta_std": dx.std(0, ddof=1) + 1e-6,
        }
        for k, v in expected.items():
            mine = np.asarray(stats.get(k, []), dtype=np.float64)
            if mine.shape != v.shape or not np.allclose(mine, v, rtol=1e-4, atol=1e-5):
                return False, f"at (re)fit {j} your model's {k} is {fmt(mine)}; that of all {m} transitions {fmt(v)}"
    return True, ""


def model_fits(mine, best, next_obs) -> tuple[bool, str]:
    """Predictions on D of your model and the reference's against D's next observations: an RMSE within 3× the
    reference's (at least 0.02)."""

    def rmse(pred):
        return float(np.sqrt(np.mean((pred - next_obs) ** 2)))

    passed = rmse(mine) <= max(3 * rmse(best), 0.02)
    return passed, f"your model's RMSE on D {rmse(mine):.3g}, the reference's {rmse(best):.3g}"


# ---------------------------------------------------------------- Dyna-Q on the maze
def one_update(Q0, alpha: float) -> tuple[bool, str]:
    """One episode of Q-learning without planning (rewards 0 until the goal): exactly one Q value, alpha."""
    nz = np.flatnonzero(Q0)
    return len(nz) == 1 and abs(Q0.flat[nz[0]] - alpha) < 1e-9, (
        f"α = {alpha:.3f}, n_planning = 0: one episode left {len(nz)} nonzero values in your Q; expected one, α: "
        "rewards are 0 until the goal and max Q[s'] = 0 at a terminal s'"
    )


def spreads(Q2, want: int) -> tuple[bool, str]:
    """After 2 episodes with 50 planning steps: at least min(10, want) nonzero Q values (the reference has want)."""
    k = np.count_nonzero(Q2)
    return k >= min(10, want), (
        f"after 2 episodes with n_planning = 50 your Q has {k} nonzero values, the "
        f"reference's {want}: replay n_planning stored (s, a) pairs after EVERY real step"
    )


# How much longer than the shortest path the reference's greedy path may be after 15 episodes with 50 planning steps.
# Measured over 1000 drawn (start, seed) cases (benchmarks/seed_robustness.py's method, issue 33): 79 % shortest,
# then +2 (13.6 %), +4 (5.2 %), +6 (0.9 %), +8 (0.7 %), +10 (0.4 %), +12 (0.1 %): ε-greedy Dyna-Q settles on a longer
# route now and then. The old margin of 4 failed the reference in 2.1 % of draws. A Dyna-Q that does not plan never
# reaches the goal in 65 % of draws and is otherwise within 2 steps, so the margin is not what catches it.
NEAR_MARGIN = 16


def near_shortest(Q, steps, env) -> tuple[bool, str]:
    """After 15 episodes: a greedy path to the goal at most ``NEAR_MARGIN`` steps longer than the shortest, and no
    episode shorter than the shortest path."""
    from labkit.mbrl.dyna import greedy_path_length, shortest_path_length

    length = greedy_path_length(Q, env)
    shortest = shortest_path_length(env)
    reached = length is not None and within(length, shortest + NEAR_MARGIN, scale=NEAR_MARGIN)
    return reached and np.all(steps >= shortest), (
        f"after 15 episodes your greedy path takes {length} steps (None: never reaches the goal), at most "
        f"{shortest + NEAR_MARGIN} expected"
        + ("" if np.all(steps >= shortest) else f"; an episode of {int(steps.min())} steps")
    )


def counted_steps(steps, n_real: int) -> tuple[bool, str]:
    """One episode's returned step count against the ``n_real`` env.step calls the env saw."""
    passed = steps == [n_real]
    return passed, f"one episode of {n_real} real steps (env.step calls): your steps {steps}, expected [{n_real}]"


def replayed_uniformly(Q, visits, prices, within) -> tuple[bool, str]:
    """A Dyna-Q episode in a ``PricedMazeEnv`` (``cases.PRICED``): do the planning replays of each pair, read off
    ``Q``, look like uniform draws over the distinct pairs seen so far? ``within(counts, mean, variance)`` → (passed,
    worst cell, its z) is the judge's statistic (the kit's ``counts_within``)."""
    from labkit.mbrl.dyna import planning_replays, uniform_replays
    from labkit_hidden.mbrl_cases import PRICED

    visits = [(int(s), int(a)) for s, a in visits]
    picks = planning_replays(Q, visits, prices, PRICED["alpha"])
    mean, var = uniform_replays(visits, PRICED["n_planning"], np.shape(prices))
    ok, (s, a), z = within(picks, mean, var)
    return ok, (
        f"a maze where every (s, a) pays its own reward (γ = 0, α = {PRICED['alpha']}, {PRICED['n_planning']} "
        f"planning steps after each of {len(visits)} real steps): pair (s, a) = ({s}, {a}), visited "
        f"{visits.count((s, a))} times, was replayed {picks[s, a]:.0f} times; uniform draws over the distinct pairs "
        f"seen so far replay it {mean[s, a]:.1f} ± {np.sqrt(var[s, a]):.1f} times (z = {z:.1f}): draw every stored "
        "pair equally often, however often it was visited"
    )


def explores(actions, within, n_actions: int = 4) -> tuple[bool, str]:
    """Episodes with ε = 1 (``cases.WANDER_STEPS``): each real action a fresh uniform draw — every action about
    equally often, and the previous action repeated about 1 time in ``n_actions``. ``within``: the kit's
    ``counts_within``."""
    a = np.asarray(actions, dtype=np.int64).reshape(-1)
    if len(a) < 20 or a.min() < 0 or a.max() >= n_actions:
        return False, f"ε = 1: the env saw {len(a)} actions {sorted(set(a.tolist()))[:6]}; expected 20 or more in 0..3"
    n = len(a)
    repeats = int((a[1:] == a[:-1]).sum())
    p = 1 / n_actions
    counts = np.bincount(a, minlength=n_actions)
    ok, (worst,), z = within(counts, np.full(n_actions, n * p), np.full(n_actions, n * p * (1 - p)))
    again, _, z2 = within([repeats], [(n - 1) * p], [(n - 1) * p * (1 - p)])
    return ok and again, (
        f"two episodes with ε = 1 (seed 0), {n} real steps: action {worst} taken {counts[worst]} times (z = {z:.1f}"
        f"), the previous action repeated {repeats} times (z = {z2:.1f}); uniform draws give {n * p:.0f}"
        f" and {(n - 1) * p:.0f}: with probability ε take a random action, drawn afresh each step"
    )


# ---------------------------------------------------------------- DAgger on InvertedDoublePendulum and Pendulum-v1
def _zero_rows(x):  # the rows rollout pads after an episode ended
    return np.all(np.abs(x) < 1e-12, axis=1)


def labelled(counts, obs, acts, expert) -> tuple[bool, str]:
    """No padded (all-zero) rows among the labelled states ``obs``, and every label ``acts`` the expert's."""
    padded = np.flatnonzero(_zero_rows(obs))
    want = expert(obs)
    i = int(np.abs(acts - want).argmax())
    return _first(
        (
            not len(padded),
            f"round {int(np.searchsorted(counts, padded[:1].sum(), side='right'))} holds "
            f"{len(padded)} all-zero rows: the rollout pads episodes that ended early; label traj.obs[traj.alive]",
        ),
        (np.allclose(acts, want, atol=1e-4), f"state {i}: your label {acts[i, 0]:.4g}, the expert's {want[i, 0]:.4g}"),
    )


def only_visited(gain: float, seed: int, mine) -> tuple[bool, str]:
    """DAgger's round 0 with ``toppling_expert(gain)``, whose 3 episodes (≤ 30 steps, from ``seed``) end early:
    ``mine`` must be exactly the visited states (no padding)."""
    from labkit.mbrl.experts import toppling_expert

    traj = rollout(toppling_expert(gain), MUJOCO_TASK, 3, seed=seed, max_steps=30)
    want = traj.obs[traj.alive]
    return mine.shape == want.shape and np.allclose(mine, want, atol=1e-4), (
        f"a round-0 expert that knocks the poles over (seed {seed}): its episodes end after "
        f"{traj.lengths.tolist()} steps, {len(want)} states; you labelled {len(mine)}"
        + (f", {int(_zero_rows(mine).sum())} of them all zeros" if mine.ndim == 2 else "")
        + "; label traj.obs[traj.alive]"
    )


def round_starts(obs, counts, seed: int, per_round: int) -> tuple[bool, str]:
    """Rounds r ≥ 1 of a DAgger run (``counts``: labels after each round): each of their ``per_round`` episodes starts
    from ``env.reset(seed=seed + 1000 * r + i)``, as ``mbrl.rollout(…, seed=seed + 1000 * r)`` starts them."""
    import gymnasium as gym

    env = gym.make(MUJOCO_TASK)
    try:
        for r in range(1, len(counts)):
            seg = np.asarray(obs[counts[r - 1] : counts[r]], dtype=np.float64)
            for i in range(per_round):
                start = env.reset(seed=seed + 1000 * r + i)[0]
                if not len(seg) or np.abs(seg - start).max(1).min() > 1e-5:
                    return False, (
                        f"round {r}'s states do not include the start of its episode {i} "
                        f"(env.reset(seed = {seed} + 1000·{r} + {i})): roll round r out with "
                        "mbrl.rollout(…, seed=seed + 1000 * r)"
                    )
    finally:
        env.close()
    return True, ""


def expert_share(seg, expert) -> float:
    """The share of one MuJoCo run's steps ``seg`` (replayed step by step) that follow ``expert``'s action (1.0 when
    there is no step)."""
    from labkit_hidden.mbrl_cases import step_errors

    errors = step_errors(MUJOCO_TASK, expert, seg)
    return float(np.mean(errors < 1e-5)) if len(errors) else 1.0


def learner_drives(seg, expert) -> tuple[bool, str]:
    """Round 2's states ``seg`` (one MuJoCo run, replayed step by step): fewer than half follow the expert's action."""
    share = expert_share(seg, expert)
    return len(seg) >= 5 and share < 0.5, f"round 2: {share:.0%} of its {len(seg)} steps follow the expert's action"


def expert_mixed(seg, expert) -> tuple[bool, str]:
    """Round 1's states ``seg`` with β_rampdown = 2 (β = ½; replayed step by step): between 20 % and 80 % follow the
    expert's action (the reference's share over 12 seeds: 39–56 % of 79 steps, sd ≈ 6 %)."""
    share = expert_share(seg, expert)
    return len(seg) >= 5 and 0.2 <= share <= 0.8, (
        f"round 1 (β = ½): {share:.0%} of its {len(seg)} steps follow the expert's action, expected about half"
    )


def imitates(mine, best, expert, test_obs) -> tuple[bool, str]:
    """A policy's actions ``(on its data, its data, on expert test states)`` against the expert's: the squared error
    within 3× the reference's ``best`` (and at least 1e-3 on its data, 2e-3 on ``test_obs``)."""

    def mse(e):  # on its data
        return float(np.mean((e[0] - expert(e[1])) ** 2))

    def test(e):  # on the expert's test states
        return float(np.mean((e[2] - expert(test_obs)) ** 2))

    return mse(mine) <= max(3 * mse(best), 1e-3) and test(mine) <= max(3 * test(best), 2e-3), (
        f"your policy's squared error to the expert {mse(mine):.3g} on its data, {test(mine):.3g} on expert test "
        f"states; the reference's {mse(best):.3g} and {test(best):.3g}"
    )


def swings_up(mine, best, seed: int) -> tuple[bool, str]:
    """Pendulum policies on the (θ, θ̇) grid: ``mine`` recovers 80% of the gap from random to ``best`` (10 episodes)."""
    from labkit_hidden.mbrl_policy_grid import grid_policy

    def R(policy):  # its mean return over 10 episodes
        return evaluate(policy, n_episodes=10, seed=seed).mean()

    mine = R(grid_policy(mine))
    best = R(grid_policy(best))
    rand = R(random_policy(seed=seed))
    return within(mine - rand, 0.8 * (best - rand), scale=0.2 * (best - rand), at_least=True), (
        f"section 7's run (seed 0, the reference CEM expert) in the grader's "
        f"Pendulum-v1: yours {mine:.0f}, the reference's {best:.0f}, random "
        f"{rand:.0f} (mean of 10 episodes)"
    )
