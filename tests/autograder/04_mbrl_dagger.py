"""Lesson 04's hidden checks (instructor-only), on the kit; cases and domain re-runs: labkit_hidden.mbrl_cases,
diagnose, replay."""

import numpy as np

from labkit.grader.authoring import (
    FirstStepSpy,
    Recorder,
    Unusable,
    all_of,
    array,
    close,
    fit_rows,
    fmt,
    ints,
    judge,
    kernel,
    probe,
    recorded,
    records,
    row_checks,
    training_call,
    value,
)

GRADING_PARAMETERS = {
    "N_RANDOM_DATA": 300,
    "MODEL_FIT_STEPS": 300,
    "N_EVAL": 3,
    "COMPARE_PLANNERS": False,
    "MBRL_PLANNERS": ("CEM",),
    "MBRL_SEEDS": 1,
    "MBRL_STEPS": 80,
    "MBRL_EVAL_AT": (80,),
    "DYNA_SEEDS": 1,
    "DYNA_EPISODES": 15,
    "IMITATION_SEEDS": 1,
    "BC_DEMOS": (2,),
    "DAGGER_ROUNDS": 4,
    "IMITATION_EVAL": 3,
    "POLICY_FIT_STEPS": 400,
    "MUJOCO_ROUNDS": 2,
    "MUJOCO_EVAL": 2,
}
CELL_TIMEOUT = 180
NOTEBOOK_TIMEOUT = 600
PROBE_TIMEOUT = 60


def known(result):
    """A ``row_checks`` row's function whose ``(passed, why)`` is already known."""

    def fn():
        return result

    return fn


@kernel
def f32(x):
    import torch

    return torch.as_tensor(x, dtype=torch.float32)


@probe("q1_normalization_stats")
def stats_of_random_transitions(ns, rng):
    n = int(rng.integers(20, 80))
    d = int(rng.integers(2, 5))
    a = int(rng.integers(1, 3))
    obs = f32(rng.normal(0, 2, (n, d)))
    act = f32(rng.uniform(-2, 2, (n, a)))
    got = ns["normalization_stats"](obs, act, obs + f32(rng.normal(0.3, 0.5, (n, d))))
    still = ns["normalization_stats"](obs, act * 0, obs)  # next_obs = obs, actions 0: those columns' std is eps alone
    still = still if isinstance(still, dict) else {}
    zero = f32(rng.normal(0, 1, (n, d))) * 0  # observations at 0 that move by about eps / 2: eps is added, not a floor
    tiny = ns["normalization_stats"](zero, act, zero + f32(rng.normal(0, 5e-7, (n, d))))
    tiny = tiny if isinstance(tiny, dict) else {}
    return {
        "tiny": tiny.get("delta_std"),
        "n": n,
        "d": d,
        "a": a,
        "still": still.get("delta_std"),
        "still_in": still.get("input_std"),
        **{k: got[k] for k in ("input_mean", "input_std", "delta_mean", "delta_std") if k in got},
    }


def input_column(d):
    """``describe`` of a statistic of the inputs [obs, actions] with ``d``-dimensional observations."""

    def describe(idx):
        return f"column {idx[0]} (" + (f"observation {idx[0]})" if idx[0] < d else f"action {idx[0] - d})")

    return describe


@judge(
    "q1_normalization_stats",
    rules={"of the inputs": "input_stats", "of the targets": "delta_stats", "eps added": "eps"},
)
def stats_match(got, ref, ctx):
    d = ref["d"]
    of = {"input": "the inputs [obs, actions]", "delta": "the targets next_obs − obs"}
    stats = [
        close(
            got,
            ref,
            f"{part}_{stat}",
            f"{stat} of {of[part]}",
            rtol=1e-5,
            atol=1e-6,
            case=f"{ref['n']} random transitions ({d}-dim observations, {ref['a']}-dim actions)",
            describe=input_column(d) if part == "input" else None,
        )
        for part in of
        for stat in ("mean", "std")
    ]
    constant = [
        close(
            got,
            ref,
            k,
            "",
            rtol=1e-3,
            atol=0,
            case=f"{ref['n']} transitions with next_obs = obs and actions 0 (constant targets and actions: their std "
            f"is eps alone), {name}",
        )
        for k, name in (("still", "delta_std"), ("still_in", "input_std"))
    ]
    constant.append(
        close(
            got,
            ref,
            "tiny",
            "",
            rtol=1e-3,
            atol=0,
            case=f"{ref['n']} transitions whose observations move by about eps / 2 (the std plus eps, not at least "
            "eps), delta_std",
        )
    )
    return stats + [all_of(constant, "eps added to every std (a constant column)", weight=0.5)]


@probe("q2_dynamics_model")
def random_model_on_random_transitions(ns, rng):
    import torch

    d, a, h, b = (int(rng.integers(lo, hi)) for lo, hi in ((2, 5), (1, 3), (4, 17), (5, 30)))
    model = ns["DynamicsModel"](obs_dim=d, act_dim=a, hidden=h)
    with torch.no_grad():
        for p in model.net.parameters():
            p.copy_(f32(rng.normal(0, 0.7, tuple(p.shape))))
    model.set_normalization(
        {
            "input_mean": f32(rng.normal(0, 1, d + a)),
            "input_std": f32(rng.uniform(0.5, 2, d + a)),
            "delta_mean": f32(rng.normal(0, 0.3, d)),
            "delta_std": f32(rng.uniform(0.1, 1, d)),
        }
    )
    obs = f32(rng.normal(0, 1, (b, d)))
    act = f32(rng.normal(0, 1, (b, a)))
    with torch.no_grad():
        return {
            "b": b,
            "d": d,
            "normalized_delta": model.normalized_delta(obs, act),
            "forward": model(obs, act),
            "loss": model.loss(obs, act, obs + f32(rng.normal(0, 0.5, (b, d)))),
            "one_row": model(obs[:1], act[:1]),
        }


def transition_and_dimension(idx):
    return f"transition {idx[0]}, dimension {idx[1]}"


@judge(
    "q2_dynamics_model",
    rules={"normalized_delta": "normalized", "forward": "forward", "a batch of one": "any_batch", "the loss": "loss"},
)
def model_matches(got, ref, ctx):
    case = f"a random {ref['d']}-dim model (random weights and statistics) on {ref['b']} random transitions"
    outputs = (
        ("normalized_delta", "normalized_delta: g_θ of the normalised input", 1e-6, 1),
        ("forward", "forward: the predicted next observations", 1e-6, 1),
        ("one_row", "a batch of one transition", 1e-6, 0.5),
        ("loss", "the loss in normalised units (mean over batch and dimensions)", 1e-7, 1),
    )
    return [
        close(
            got,
            ref,
            k,
            what,
            rtol=1e-5,
            atol=atol,
            case=case,
            weight=w,
            central=w == 1,
            describe=transition_and_dimension if k != "loss" else None,
        )
        for k, what, atol, w in outputs
    ]


@probe("q3_open_loop_rollout")
def rollouts_of_random_actions(ns, rng):
    import torch

    from labkit import mbrl

    b = int(rng.integers(2, 9))
    h = int(rng.integers(3, 25))
    obs0 = torch.as_tensor(mbrl.pendulum_obs(rng.uniform(-3, 3, b), rng.uniform(-4, 4, b)))
    actions = f32(rng.uniform(-2, 2, (b, h, 1)))
    W = f32(rng.normal(0, 0.3, (4, 3)))

    def random_model(s, a):
        return s + torch.tanh(torch.cat([s, a], -1) @ W)

    return {
        "b": b,
        "h": h,
        "true": ns["open_loop_rollout"](mbrl.pendulum_dynamics, obs0, actions),
        "model": ns["open_loop_rollout"](random_model, obs0, actions),
    }


def start_and_step(idx):
    return f"start {idx[0]}, " + ("obs0 itself" if idx[1] == 0 else f"predicted state {idx[1]}")


@judge("q3_open_loop_rollout", rules={"open-loop rollout": "rollout"})
def rollouts_match(got, ref, ctx):
    return [
        close(
            got,
            ref,
            k,
            f"open-loop rollout of {name}",
            rtol=1e-5,
            atol=1e-5,
            describe=start_and_step,
            central=True,
            case=f"{ref['b']} pendulum starts, {ref['h']} random actions each",
        )
        for k, name in (("true", "the true pendulum dynamics"), ("model", "a random model"))
    ]


@probe("q4_random_shooting", uses=["q3_open_loop_rollout"])
def random_shooting_plans(ns, rng):
    from labkit_hidden.mbrl_cases import planner_cases

    return planner_cases(ns["random_shooting"], rng, n_candidates=600)


@probe("q5_cem", uses=["q3_open_loop_rollout"])
def cem_plans(ns, rng):
    from labkit_hidden.mbrl_cases import planner_cases

    return planner_cases(ns["cem"], rng, FirstStepSpy, n_candidates=200, n_elites=20, n_iters=3, alpha=0.1)


def planner_checks(got, ref, what):
    """q4 and q5: a planner's first actions on 12 grader states (against the reference's, same generator seed), its
    actions' range, their independence of the batch, and closed-loop MPC replayed under the true dynamics."""
    from labkit_hidden.mbrl_diagnose import closed_loop, same_plans, state_name

    states = array(ref, "states")

    def state_of(idx):
        return state_name(states, idx[0])

    def first(key):  # the first action of each of the 12 states' plans
        return array(got, key, shape=(12, 1))

    def in_the_box():
        a = first("actions")
        return np.all(np.isfinite(a)) and np.all(
            np.abs(a) <= 2 + 1e-5
        ), f"your actions span [{a.min():.3g}, {a.max():.3g}]"

    def batch_independent():
        return same_plans(first("actions"), first("reversed")[::-1], states)

    def closed_loop_mpc():
        executed, visited = (array(got, k, shape=array(ref, k).shape) for k in ("executed", "visited"))
        return closed_loop(array(ref, "starts"), executed, visited, array(ref, "visited"), array(ref, "executed"))

    actions = close(
        got,
        ref,
        "actions",
        f"{what}: the first action of the best candidate (same generator seed)",
        rtol=0,
        atol=1e-4,
        case="12 grader states, true dynamics, horizon 15",
        weight=2,
        central=True,
        describe=state_of,
    )
    return [actions] + row_checks(
        f"{what}, 12 grader states",
        (f"{what}: one action per state, in [-2, 2]", 0.25, False, in_the_box),
        (f"{what}: plans do not depend on the rest of the batch", 0.5, False, batch_independent),
        (f"{what}: closed-loop MPC from 4 hanging starts (80 steps, true dynamics)", 1, False, closed_loop_mpc),
    )


PLANNER_RULES = {  # the card's rules of q4 and q5 (the checks both planners share)
    "first action of the best candidate": "best_first_action",
    "one action per state": "box",
    "do not depend on the rest": "independent",
    "closed-loop MPC": "closed_loop",
}
CEM_RULES = {**PLANNER_RULES, "first iteration samples": "first_sample", "is refit to the elites": "refit"}


@judge("q4_random_shooting", rules=PLANNER_RULES)
def random_shooting_checks(got, ref, ctx):
    return planner_checks(got, ref, "random shooting")


@judge("q5_cem", rules=CEM_RULES)
def cem_checks(got, ref, ctx):
    from labkit_hidden.mbrl_cases import CEM_WATCH as run
    from labkit_hidden.mbrl_replay import cem_first_actions, sampling_refit

    checks = planner_checks(got, ref, "CEM")
    case = f"3 grader states, {run['n_candidates']} candidates, {run['n_elites']} elites, α = {run['alpha']}"
    mine, why = cem_first_actions(value(got, "spy", {}), int(got["seed"]) + 10_000, **run)
    best, _ = cem_first_actions(value(ref, "spy", {}), int(ref["seed"]) + 10_000, **run)
    if mine is None or best is None:
        unknown = known((False, why or "no evidence"))
        return checks + row_checks(
            case, ("CEM: the sampling distribution, iteration by iteration", 0.5, False, unknown)
        )
    whats = (
        "CEM: the first iteration samples N((low + high)/2, ((high − low)/2)²)",
        "CEM: the mean is refit to the elites (smoothed) after each iteration",
        "CEM: the std is refit to the elites (smoothed) after each iteration",
    )
    refits = sampling_refit(mine, best, fmt)
    return checks + row_checks(case, *((what, w, w == 1, known(r)) for what, w, r in zip(whats, (0.5, 1, 1), refits)))


@probe("q6_mbrl_loop", uses=["q1_normalization_stats", "q2_dynamics_model"])
def loop_with_a_feedback_planner(ns, rng):
    import torch

    from labkit_hidden.mbrl_cases import loop_case

    norms = []
    rec = Recorder(ns, {"fit_model": training_call})

    def summary(self, stats):  # set_normalization's statistics, as lists of floats
        return {k: [float(x) for x in torch.as_tensor(v).reshape(-1)] for k, v in stats.items()}

    def note():  # what the planner notes at each call: normalisations and fits so far
        return [len(norms), rec.count("fit_model")]

    spies = (rec, recorded(ns["DynamicsModel"], "set_normalization", norms, summary))
    ev = loop_case(ns["mbrl_loop"], ns["MBRLConfig"], rng, spies, note=note)
    return {**ev, "fits": rec.calls["fit_model"], "norms": norms}


@judge(
    "q6_mbrl_loop",
    rules={
        "the data set D": "data",
        "planner's actions are executed": "acting",
        "ALL the data": "refit_all",
        "one model, one optimizer": "one_optimizer",
        "normalisation is recomputed": "normalisation",
        "model fits": "fits",
        "the curve": "curve",
    },
)
def loop_checks(got, ref, ctx):
    from labkit_hidden.mbrl_cases import LOOP_EPISODE
    from labkit_hidden.mbrl_diagnose import (
        evaluated_after_refits,
        feedback_executed,
        loop_data,
        model_fits,
        renormalised,
    )

    n0 = ref["n_random"]
    seed = ref["seed"]
    n = n0 + 40  # D's size
    rows = [n0 + 10 * j for j in range(5)]  # D's size at the first fit and at the 4 refits

    def data_set(*keys):  # D's arrays
        return [array(got, k, shape=(n, 1 if k == "actions" else 3)) for k in keys]

    def collected():
        return loop_data(*data_set("obs", "actions", "next_obs"), n0, seed, LOOP_EPISODE)

    def executed():
        return feedback_executed(*data_set("obs", "actions"), n0, ref["gains"])

    def fitted_on():
        return data_set("obs", "actions", "next_obs"), rows

    def normalised():
        return renormalised(*data_set("obs", "actions", "next_obs"), rows, records(got, "norms"), fmt)

    def fits_the_data():
        return model_fits(array(got, "fit", shape=(n, 3)), array(ref, "fit", shape=(n, 3)), array(ref, "next_obs"))

    def curve():
        return evaluated_after_refits(ints(got, "curve_steps"), value(got, "plans"), n0, n)

    fits = fit_rows(got, "fit_model", fitted_on, [300] + [50] * 4, "model", lr=records(ref, "fits")[0].get("lr"))
    return row_checks(
        f"cfg.n_random = {n0}, 40 planned steps, refit_every = 10, seed {seed}",
        ("the data set D: the random phase, then the real transitions in order", 1, True, collected),
        ("after the random phase the planner's actions are executed", 1, True, executed),
        *fits,
        ("the normalisation is recomputed from all of D before every fit", 1, True, normalised),
        ("the returned model fits the data set", 0.5, False, fits_the_data),
        ("the curve: an evaluation at each step in eval_at, after that step's refit", 0.5, True, curve),
    )


@probe("q7_dyna_q")
def dyna_q_runs(ns, rng):
    from labkit_hidden.mbrl_cases import dyna_cases

    return dyna_cases(ns["dyna_q"], rng)


@judge(
    "q7_dyna_q",
    rules={
        "Q-learning update": "q_update",
        "planning spreads": "planning",
        "greedy path": "learns",
        "planning draws every stored": "uniform_pairs",
        "steps: the real steps": "steps",
        "ε-greedy": "exploration",
    },
)
def dyna_q_checks(got, ref, ctx):
    from labkit.grader.authoring.stats import counts_within
    from labkit.mbrl.dyna import DynaMazeEnv, shortest_path_length
    from labkit_hidden.mbrl_diagnose import (
        counted_steps,
        explores,
        near_shortest,
        one_update,
        replayed_uniformly,
        spreads,
    )

    env = DynaMazeEnv(start=tuple(ref["start"]))

    def Q(key):  # a returned Q-table
        return array(got, key, shape=(54, 4))

    def updated():
        return one_update(Q("Q0"), ref["alpha"])

    def spread():
        return spreads(Q("Q2"), np.count_nonzero(array(ref, "Q2")))

    def reaches_the_goal():
        return near_shortest(Q("Q"), array(got, "steps", shape=(15,)), env)

    def uniform_replays():
        return replayed_uniformly(Q("priced_Q"), value(got, "visits", []), ref["prices"], counts_within)

    def real_steps():
        return counted_steps(ints(got, "priced_steps"), len(value(got, "visits", [])))

    def explored():
        return explores(ints(got, "wander"), counts_within)

    return row_checks(
        f"the Dyna Maze from start cell {tuple(ref['start'])} (shortest path {shortest_path_length(env)} steps), seed "
        f"{ref['seed']}",
        ("the Q-learning update (one episode, no planning)", 1, True, updated),
        ("planning spreads the reward after every real step", 1, True, spread),
        (
            "Dyna-Q with 50 planning steps: after 15 episodes the greedy path reaches the goal",
            1.5,
            True,
            reaches_the_goal,
        ),
        ("planning draws every stored (s, a) uniformly, not by how often it was visited", 1, True, uniform_replays),
        ("steps: the real steps of each episode (the lesson's learning curve)", 0.5, True, real_steps),
        ("ε-greedy: with probability ε a fresh uniform random action", 1, True, explored),
    )


@probe("q8_dagger", uses=["q5_cem"])  # the notebook's expert (section 7) plans with cem
def dagger_runs(ns, rng):
    # DAgger's cases (fit_policy spied); section 7's pendulum run for seed 0 (its expert: the reference CEM), on a grid
    from labkit_hidden.mbrl_cases import dagger_cases, distilled_grid

    rec = Recorder(ns, {"fit_policy": training_call})
    names = ("dagger", "expert", "make_policy", "DAGGER_ROUNDS", "POLICY_FIT_STEPS")
    ev = {
        **dagger_cases(ns["dagger"], rng, watch=(rec,)),
        "fits": rec.calls["fit_policy"],
        "missing": [k for k in names[1:] if k not in ns],
    }
    return {**ev, "pendulum_grid": None if ev["missing"] else distilled_grid(*(ns[k] for k in names))}


def state_of_round_0(idx):
    return f"state {idx[0]} of round 0, component {idx[1]}"


@judge(
    "q8_dagger",
    rules={
        "round 0": "round0",
        "roll out with seed": "seeds",
        "every visited state labelled": "labels",
        "ALL the data": "aggregate",
        "one model, one optimizer": "one_optimizer",
        "round 1 (β = ½)": "beta",
        "the learner drives": "beta",
        "on_round(": "callback",
        "labels: the cumulative": "counts",
        "policy is fit to the aggregated": "fits",
        "distils swings up": "distils",
    },
)
def dagger_checks(got, ref, ctx):
    from labkit import mbrl
    from labkit.mbrl.experts import LQRExpert
    from labkit_hidden import mbrl_diagnose as d
    from labkit_hidden.mbrl_policy_grid import GRID

    lqr = LQRExpert(mbrl.MUJOCO_TASK)
    seed = ref["seed"]
    expert_run = mbrl.rollout(lqr, mbrl.MUJOCO_TASK, 2, seed=seed, max_steps=40)
    case = f"InvertedDoublePendulum-v5, LQR expert, 3 rounds of 2 rollouts ≤ 40 steps, β_rampdown = 2, seed {seed}"

    def labelled_data():  # the cumulative label counts, the labelled states, their labels (read when called)
        counts = ints(got, "labels")
        obs = array(got, "obs")
        if len(counts) != 3 or obs.ndim != 2 or obs.shape[1] != 9:
            raise Unusable(f"expected 3 cumulative label counts and (N, 9) states; got {counts} and shape {obs.shape}")

        def actions():
            return array(got, "actions", shape=(len(obs), 1))

        return counts, obs, actions

    def round_0():
        counts, obs, _ = labelled_data()
        return close(
            {"v": obs[: counts[0]]},
            {"v": expert_run.obs[expert_run.alive]},
            "v",
            "round 0 (β = 1): the expert's rollouts, every visited state",
            rtol=0,
            atol=1e-4,
            case=f"{case}, round 0",
            central=True,
            describe=state_of_round_0,
        )

    def round_starts():
        counts, obs, _ = labelled_data()
        return d.round_starts(obs, counts, seed, 2)

    def labelled():
        counts, obs, actions = labelled_data()
        return d.labelled(counts, obs, actions(), lqr)

    def only_visited():
        return d.only_visited(ref["push"], ref["push_seed"], array(got, "push_obs"))

    def on_round():
        n = len(array(got, "push_obs"))
        calls = value(got, "rounds")
        passed = calls == [[0, n, True]]
        return passed, f"one round of {n} labels: your on_round calls {calls}, expected [[0, {n}, True]]"

    def cumulative():
        counts, obs, _ = labelled_data()
        increasing = all(a < b for a, b in zip(counts, counts[1:]))
        return increasing and counts[-1] == len(obs), f"labels {counts}, {len(obs)} states"

    def fitted_on():
        counts, obs, actions = labelled_data()
        return (obs, actions()), counts

    def round_1():
        counts, obs, _ = labelled_data()
        return d.expert_mixed(obs[counts[0] : counts[1]], lqr)

    def round_2():
        counts, obs, _ = labelled_data()
        return d.learner_drives(obs[counts[1] : counts[2]], lqr)

    def imitates():
        mine, best = (tuple(array(e, k) for k in ("fit", "obs", "on_test")) for e in (got, ref))
        return d.imitates(mine, best, lqr, array(ref, "test_obs"))

    def swings_up():
        if value(got, "pendulum_grid") is None:
            missing = value(got, "missing") or "?"
            return False, f"the notebook's section-7 definitions {missing} are missing (a cell raised)"
        mine = array(got, "pendulum_grid", shape=(GRID[0] * GRID[1], 1))
        return d.swings_up(mine, array(ref, "pendulum_grid"), int(ctx.rng("q8 rollouts").integers(0, 10_000)))

    fits = fit_rows(got, "fit_policy", fitted_on, [150] * 3, "policy", count=True, lr=records(ref, "fits")[0].get("lr"))
    return row_checks(
        case,
        ("round 0", 1, True, round_0),
        ("rounds 1 and 2 roll out with seed + 1000·r", 1, True, round_starts),
        ("every visited state labelled by the expert, and only those", 1, True, labelled),
        ("every visited state labelled, and only those (episodes that end early)", 1, True, only_visited),
        ("on_round(r, labels so far, policy) after each round", 0.3, False, on_round),
        ("labels: the cumulative number of labels after each round", 0.3, False, cumulative),
        *fits,
        ("round 1 (β = ½): the expert drives about half the steps", 1, True, round_1),
        ("from round β_rampdown on (β = 0) the learner drives", 1, True, round_2),
        ("the policy is fit to the aggregated data", 0.5, False, imitates),
        ("the pendulum policy your dagger distils swings up in the grader's env", 1, False, swings_up),
    )
