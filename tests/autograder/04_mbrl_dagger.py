"""Hidden checks of lesson 04 (model-based RL and DAgger), on the authoring kit. Instructor-only: never shipped.

Each exercise is judged alone (``uses``), and spies check the steps each card names beside the outcome: CEM's
first-step candidates, the MBRL loop's fits and normalisations, DAgger's fits. Planners are replayed under the true
dynamics, DAgger's rounds in MuJoCo and its distilled pendulum policy in the grader's env. Cases: the reference's.
"""
import numpy as np

from labkit.grader.authoring import (FirstStepSpy, Recorder, Unusable, array, close, first_problem, fit_rows, fmt, ints,
                                     judge, kernel, probe, recorded, records, row_checks, training_call, value)

GRADING_PARAMETERS = {"N_RANDOM_DATA": 300, "MODEL_FIT_STEPS": 300, "N_EVAL": 3, "COMPARE_PLANNERS": False,
                      "MBRL_PLANNERS": ("CEM",), "MBRL_SEEDS": 1, "MBRL_STEPS": 80, "MBRL_EVAL_AT": (80,), "DYNA_SEEDS": 1,
                      "DYNA_EPISODES": 15, "IMITATION_SEEDS": 1, "BC_DEMOS": (2,), "DAGGER_ROUNDS": 4, "IMITATION_EVAL": 3,
                      "POLICY_FIT_STEPS": 400, "MUJOCO_ROUNDS": 2, "MUJOCO_EVAL": 2}
CELL_TIMEOUT, NOTEBOOK_TIMEOUT, PROBE_TIMEOUT = 180, 600, 60


@kernel
def f32(x):
    import torch
    return torch.as_tensor(x, dtype=torch.float32)


# ---------------------------------------------------------------- q1-q3: exact functions on random inputs
@probe("q1_normalization_stats")
def stats_of_random_transitions(ns, rng):
    n, d, a = int(rng.integers(20, 80)), int(rng.integers(2, 5)), int(rng.integers(1, 3))
    obs, act = f32(rng.normal(0, 2, (n, d))), f32(rng.uniform(-2, 2, (n, a)))
    got = ns["normalization_stats"](obs, act, obs + f32(rng.normal(0.3, 0.5, (n, d))))
    return {"n": n, "d": d, "a": a, **{k: got[k] for k in ("input_mean", "input_std", "delta_mean", "delta_std") if k in got}}


@judge("q1_normalization_stats")
def stats_match(got, ref, ctx):
    d, of = ref["d"], {"input": "the inputs [obs, actions]", "delta": "the targets next_obs − obs"}
    col = lambda idx: f"column {idx[0]} (" + (f"observation {idx[0]})" if idx[0] < d else f"action {idx[0] - d})")  # noqa: E731
    return [close(got, ref, f"{part}_{stat}", f"{stat} of {of[part]}", rtol=1e-5, atol=1e-6, central=True,
                  case=f"{ref['n']} random transitions ({d}-dim observations, {ref['a']}-dim actions)",
                  describe=col if part == "input" else None) for part in of for stat in ("mean", "std")]


@probe("q2_dynamics_model")
def random_model_on_random_transitions(ns, rng):
    import torch
    d, a, h, b = int(rng.integers(2, 5)), int(rng.integers(1, 3)), int(rng.integers(4, 17)), int(rng.integers(5, 30))
    model = ns["DynamicsModel"](obs_dim=d, act_dim=a, hidden=h)
    with torch.no_grad():
        for p in model.net.parameters():
            p.copy_(f32(rng.normal(0, 0.7, tuple(p.shape))))
    model.set_normalization({"input_mean": f32(rng.normal(0, 1, d + a)), "input_std": f32(rng.uniform(0.5, 2, d + a)),
                             "delta_mean": f32(rng.normal(0, 0.3, d)), "delta_std": f32(rng.uniform(0.1, 1, d))})
    obs, act = f32(rng.normal(0, 1, (b, d))), f32(rng.normal(0, 1, (b, a)))
    nxt = obs + f32(rng.normal(0, 0.5, (b, d)))
    with torch.no_grad():
        return {"b": b, "d": d, "normalized_delta": model.normalized_delta(obs, act), "forward": model(obs, act),
                "loss": model.loss(obs, act, nxt), "one_row": model(obs[:1], act[:1])}


@judge("q2_dynamics_model")
def model_matches(got, ref, ctx):
    case = f"a random {ref['d']}-dim model (random weights and statistics) on {ref['b']} random transitions"
    row = lambda idx: f"transition {idx[0]}, dimension {idx[1]}"  # noqa: E731
    return [close(got, ref, k, what, rtol=1e-5, atol=atol, case=case, weight=w, central=w == 1,
                  describe=row if k != "loss" else None) for k, what, atol, w in (
        ("normalized_delta", "normalized_delta: g_θ of the normalised input", 1e-6, 1),
        ("forward", "forward: the predicted next observations", 1e-6, 1), ("one_row", "a batch of one transition", 1e-6, .5),
        ("loss", "the loss in normalised units (mean over batch and dimensions)", 1e-7, 1))]


@probe("q3_open_loop_rollout")
def rollouts_of_random_actions(ns, rng):
    import torch
    from labkit import mbrl
    b, h = int(rng.integers(2, 9)), int(rng.integers(3, 25))
    obs0 = torch.as_tensor(mbrl.pendulum_obs(rng.uniform(-3, 3, b), rng.uniform(-4, 4, b)))
    actions, W = f32(rng.uniform(-2, 2, (b, h, 1))), f32(rng.normal(0, 0.3, (4, 3)))
    return {"b": b, "h": h, "true": ns["open_loop_rollout"](mbrl.pendulum_dynamics, obs0, actions),
            "model": ns["open_loop_rollout"](lambda s, a: s + torch.tanh(torch.cat([s, a], -1) @ W), obs0, actions)}


@judge("q3_open_loop_rollout")
def rollouts_match(got, ref, ctx):
    where = lambda idx: f"start {idx[0]}, " + ("obs0 itself" if idx[1] == 0 else f"predicted state {idx[1]}")  # noqa: E731
    return [close(got, ref, k, f"open-loop rollout of {name}", rtol=1e-5, atol=1e-5, describe=where, central=True,
                  case=f"{ref['b']} pendulum starts, {ref['h']} random actions each")
            for k, name in (("true", "the true pendulum dynamics"), ("model", "a random model"))]


# ---------------------------------------------------------------- q4-q5: planners
@kernel
def cem_watch():
    """The small CEM run whose first-step candidates FirstStepSpy records."""
    return {"n_candidates": 40, "n_elites": 8, "n_iters": 3, "alpha": 0.2, "horizon": 6}


@kernel
def planner_run(ns, rng, name, kwargs):
    """The planner on 12 grader states (twice: batch reversed), 80 closed-loop MPC steps from 4 hanging starts with the
    true dynamics, and (CEM) a small run from 3 of the states, watched by FirstStepSpy."""
    import numpy as np
    import torch
    from labkit import mbrl
    from labkit.mbrl.replay import mpc_rollout
    states = mbrl.pendulum_obs(rng.uniform(-np.pi, np.pi, 12), rng.uniform(-3, 3, 12))
    starts = mbrl.pendulum_obs(np.pi + rng.uniform(-0.5, 0.5, 4), rng.uniform(-0.5, 0.5, 4))  # hanging: must swing up
    seed, (low, high) = int(rng.integers(0, 2**31)), mbrl.action_bounds()
    run = lambda s, k=0, dyn=mbrl.pendulum_dynamics, **kw: ns[name](  # noqa: E731
        torch.as_tensor(s), dyn, mbrl.pendulum_reward, low=low, high=high,
        generator=torch.Generator().manual_seed(seed + k), **{"horizon": 15, **kwargs, **kw})
    out = {"states": states, "starts": starts, "seed": seed}
    with torch.inference_mode():
        out["actions"], out["reversed"] = run(states), run(states[::-1].copy())
        out["visited"], out["executed"] = mpc_rollout(lambda s, t: run(s.numpy(), t + 1), starts, 80)
        if name == "cem":
            spy = FirstStepSpy(mbrl.pendulum_dynamics, torch.as_tensor(states[:3]))
            run(states[:3], 10_000, dyn=spy, **cem_watch())
            out["spy"] = spy.evidence()
    return out


def planner_checks(got, ref, what):
    from labkit import mbrl
    from labkit.mbrl.replay import replay
    states = array(ref, "states")
    name = lambda i: f"state {i} (θ = {np.arctan2(states[i, 1], states[i, 0]):.2f} rad, θ̇ = {states[i, 2]:.2f} rad/s)"  # noqa: E731
    first = lambda k: array(got, k, shape=(len(states), 1))  # noqa: E731

    def box():
        a = first("actions")
        return np.all(np.isfinite(a)) and np.all(np.abs(a) <= 2 + 1e-5), f"your actions span [{a.min():.3g}, {a.max():.3g}]"

    def batch_independent():
        a, r = first("actions"), first("reversed")[::-1]
        i = int(np.argmax(np.abs(a - r).ravel()))
        return np.allclose(a, r, atol=1e-4), (f"{name(i)}: first action {a[i, 0]:.4g}, {r[i, 0]:.4g} with the batch "
                                              "reversed: draw one (n_candidates, horizon, act_dim) tensor for all starts")

    def closed_loop():  # the executed actions replayed from the hanging starts under the true dynamics
        acts, seen = (array(got, k, shape=array(ref, k).shape) for k in ("executed", "visited"))
        off, total = replay(array(ref, "starts"), acts, seen)
        best = mbrl.pendulum_reward(f32(array(ref, "visited")), f32(array(ref, "executed"))).numpy().sum(1).mean()
        return off is None and total.mean() >= best - 0.2 * abs(best), (
            f"step {off}: your visited states do not follow the true dynamics under your actions" if off is not None else
            f"your mean return {total.mean():.1f}, the reference planner's {best:.1f}: score candidates by the SUM of rewards")
    return [close(got, ref, "actions", f"{what}: the first action of the best candidate (same generator seed)", rtol=0,
                  atol=1e-4, case="12 grader states, true dynamics, horizon 15", describe=lambda idx: name(idx[0]),
                  weight=2, central=True)] + row_checks(
        f"{what}, 12 grader states", (f"{what}: one action per state, in [-2, 2]", .25, False, box),
        (f"{what}: plans do not depend on the rest of the batch", .5, False, batch_independent),
        (f"{what}: closed-loop MPC from 4 hanging starts (80 steps, true dynamics)", 1, False, closed_loop))


@probe("q4_random_shooting", uses=["q3_open_loop_rollout"])
def random_shooting_plans(ns, rng):
    return planner_run(ns, rng, "random_shooting", {"n_candidates": 600})


@judge("q4_random_shooting")
def random_shooting_checks(got, ref, ctx):
    return planner_checks(got, ref, "random shooting")


@probe("q5_cem", uses=["q3_open_loop_rollout"])
def cem_plans(ns, rng):
    return planner_run(ns, rng, "cem", {"n_candidates": 200, "n_elites": 20, "n_iters": 3, "alpha": 0.1})


def cem_first_steps(ev, run):
    """(iterations, starts, 2): the first action's sampling (mean, std) in the spied run, the card's eps redrawn."""
    import torch
    from labkit.mbrl.replay import first_action_fit
    eps = lambda g: [torch.randn(run["n_candidates"], run["horizon"], 1, generator=g)[:, 0, 0].double().numpy()  # noqa: E731
                     for _ in range(run["n_iters"])]
    spy = value(ev, "spy", {})
    return first_action_fit(np.asarray(value(spy, "rows", []), dtype=int), array(spy, "actions"),
                            lambda: eps(torch.Generator().manual_seed(int(ev["seed"]) + 10_000)), run["n_candidates"],
                            run["n_iters"], 3)


@judge("q5_cem")
def cem_checks(got, ref, ctx):
    run, checks = cem_watch(), planner_checks(got, ref, "CEM")
    case = f"3 grader states, {run['n_candidates']} candidates, {run['n_elites']} elites, α = {run['alpha']}"
    (mine, why), (best, _) = cem_first_steps(got, run), cem_first_steps(ref, run)
    if mine is None or best is None:
        return checks + row_checks(case, ("CEM: the sampling distribution, iteration by iteration", .5, False,
                                          lambda: (False, why or "no evidence")))
    gap, worst = np.abs(mine - best), np.abs(mine - best)[1].argmax(0)  # worst: the start of iteration 2, per statistic
    refit = lambda j, stat: (gap[1, :, j].max() < 1e-4, f"start {worst[j]}: the {stat} of the first action iteration 2 "  # noqa: E731
                             f"samples from is {mine[1, worst[j], j]:.4g}, expected {best[1, worst[j], j]:.4g}")
    return checks + row_checks(case, ("CEM: the first iteration samples N((low + high)/2, ((high − low)/2)²)", .5, False,
                                      lambda: (gap[0].max() < 1e-4, f"your first-action (mean, std) per start in iteration "
                                               f"1 {fmt(mine[0])}, expected {fmt(best[0])}")),
                               ("CEM: the mean is refit to the elites (smoothed) after each iteration", 1, True,
                                lambda: refit(0, "mean")),
                               ("CEM: the std is refit to the elites (smoothed) after each iteration", 1, True,
                                lambda: refit(1, "std")))


# ---------------------------------------------------------------- q6, q8: loops that fit a model (spied fits)
@probe("q6_mbrl_loop", uses=["q1_normalization_stats", "q2_dynamics_model"])
def loop_with_a_feedback_planner(ns, rng):
    import torch
    k1, k2, norms, plans = float(rng.uniform(0.5, 2.0)), float(rng.uniform(0.2, 1.0)), [], []

    def feedback(obs, model):  # model-free; notes how many normalisations and fits the model had had when asked
        plans.append([int(len(obs)), len(norms), rec.count("fit_model")])
        return (-k1 * obs[:, 1:2] - k2 * obs[:, 2:3]).clamp(-2, 2)
    n_random, seed = int(rng.integers(15, 30)), int(rng.integers(0, 10_000))
    cfg = ns["MBRLConfig"](n_random=n_random, n_steps=n_random + 40, refit_every=10, fit_steps_first=300, fit_steps=50,
                           batch_size=64)
    summary = lambda self, stats: {k: [float(x) for x in torch.as_tensor(v).reshape(-1)] for k, v in stats.items()}  # noqa: E731
    with Recorder(ns, {"fit_model": training_call}) as rec, recorded(ns["DynamicsModel"], "set_normalization", norms, summary):
        out = ns["mbrl_loop"](feedback, cfg, seed=seed, eval_at=(n_random, n_random + 40), n_eval=2)
    with torch.no_grad():
        fit = out["model"](f32(out["obs"]), f32(out["actions"]))
    return {"gains": [k1, k2], "n_random": n_random, "seed": seed, "obs": out["obs"], "actions": out["actions"],
            "next_obs": out["next_obs"], "fit": fit, "curve_steps": [int(c[0]) for c in out["curve"]],
            "fits": rec.calls["fit_model"], "norms": norms, "plans": plans, "model": id(out["model"])}


@judge("q6_mbrl_loop")
def loop_checks(got, ref, ctx):
    import gymnasium as gym
    from labkit import mbrl
    n0, seed, (k1, k2) = ref["n_random"], ref["seed"], ref["gains"]
    n, rows = n0 + 40, [n0 + 10 * j for j in range(5)]  # D's size at the first fit and at the 4 refits
    D = lambda *keys: [array(got, k, shape=(n, 1 if k == "actions" else 3)) for k in keys]  # noqa: E731

    def data():
        (obs, act, nxt), random = D("obs", "actions", "next_obs"), mbrl.collect_random(mbrl.PENDULUM, n0, seed)
        return first_problem(
            (np.allclose(obs[:n0], random[0], atol=1e-6) and np.allclose(act[:n0], random[1], atol=1e-6),
             "the first cfg.n_random transitions are not collect_random(mbrl.PENDULUM, cfg.n_random, seed)"),
            (np.allclose(obs[n0], gym.make(mbrl.PENDULUM).reset(seed=seed + 1_000_000)[0], atol=1e-6),
             f"transition {n0} does not start at env.reset(seed=seed + 1_000_000)"),
            (np.allclose(mbrl.pendulum_dynamics(f32(obs), f32(act)).numpy(), nxt, atol=1e-4),
             "some stored next observations are not the env's step from the stored (obs, action)"))

    def planned():
        obs, act = D("obs", "actions")
        want = np.clip(-k1 * obs[n0:, 1:2] - k2 * obs[n0:, 2:3], -2, 2)
        i = int(np.abs(act[n0:] - want).argmax())
        return np.allclose(act[n0:], want, atol=1e-4), f"planned step {i + 1}: your action {act[n0 + i, 0]:.4g}, the " \
                                                       f"planner's {want[i, 0]:.4g}"

    def renormalised():  # each (re)fit's statistics, of all of D so far
        (obs, act, nxt), norms = D("obs", "actions", "next_obs"), records(got, "norms")
        if len(norms) != len(rows):
            return False, f"set_normalization was called {len(norms)} time(s); expected 5: the first fit and 4 refits"
        for j, (stats, m) in enumerate(zip(norms, rows)):
            x, dx = np.concatenate([obs[:m], act[:m]], 1), nxt[:m] - obs[:m]
            for k, v in {"input_mean": x.mean(0), "input_std": x.std(0, ddof=1) + 1e-6, "delta_mean": dx.mean(0),
                         "delta_std": dx.std(0, ddof=1) + 1e-6}.items():
                mine = np.asarray(stats.get(k, []), dtype=np.float64)
                if mine.shape != v.shape or not np.allclose(mine, v, rtol=1e-4, atol=1e-5):
                    return False, f"at (re)fit {j} your model's {k} is {fmt(mine)}; that of all {m} transitions {fmt(v)}"
        return True, ""

    def fitted():
        rmse = lambda e: float(np.sqrt(np.mean((array(e, "fit", shape=(n, 3)) - array(ref, "next_obs")) ** 2)))  # noqa: E731
        return rmse(got) <= max(3 * rmse(ref), 0.02), f"your model's RMSE on D {rmse(got):.3g}, the reference's {rmse(ref):.3g}"

    def evaluations():  # the planner calls of the evaluations (2 episodes in lockstep): the fits the model had had
        steps, phases = ints(got, "curve_steps"), []
        for p in value(got, "plans") if isinstance(value(got, "plans"), list) else []:
            if isinstance(p, list) and len(p) == 3 and p[0] == 2 and (not phases or phases[-1] != (p[1], p[2])):
                phases.append((p[1], p[2]))
        return first_problem((steps == [n0, n], f"curve steps {steps}, expected {[n0, n]}"), (
            phases == [(1, 1), (5, 5)], f"your evaluations saw a model with (normalisations, fits) {phases}; expected "
            "[(1, 1), (5, 5)]: evaluate after the first fit and after the refit"))
    return row_checks(f"cfg.n_random = {n0}, 40 planned steps, refit_every = 10, seed {seed}",
                      ("the data set D: the random phase, then the real transitions in order", 1, True, data),
                      ("after the random phase the planner's actions are executed", 1, True, planned),
                      *fit_rows(got, "fit_model", lambda: (D("obs", "actions", "next_obs"), rows), [300] + [50] * 4, "model"),
                      ("the normalisation is recomputed from all of D before every fit", 1, True, renormalised),
                      ("the returned model fits the data set", .5, False, fitted),
                      ("evaluations at the steps in eval_at, each after that step's refit", .3, False, evaluations))


# ---------------------------------------------------------------- q7: Dyna-Q
@probe("q7_dyna_q")
def dyna_q_runs(ns, rng):
    from labkit.mbrl.dyna import DynaMazeEnv
    alpha, seed = float(rng.uniform(0.1, 0.5)), int(rng.integers(0, 10_000))
    start = [(2, 0), (5, 0), (0, 0), (5, 3), (3, 4)][int(rng.integers(0, 5))]
    run = lambda n_planning, n_episodes, **kw: ns["dyna_q"](DynaMazeEnv(start=start), n_planning=n_planning,  # noqa: E731
                                                            n_episodes=n_episodes, seed=seed, **kw)
    (Q0, _), (Q2, _), (Q, steps) = run(0, 1, alpha=alpha), run(50, 2), run(50, 15)
    return {"start": list(start), "alpha": alpha, "seed": seed, "Q0": Q0, "Q2": Q2, "Q": Q, "steps": steps}


@judge("q7_dyna_q")
def dyna_q_checks(got, ref, ctx):
    from labkit.mbrl.dyna import DynaMazeEnv, greedy_path_length, shortest_path_length
    env, alpha, Q = DynaMazeEnv(start=tuple(ref["start"])), ref["alpha"], lambda k: array(got, k, shape=(54, 4))  # noqa: E731
    shortest = shortest_path_length(env)

    def one_update():
        nz = np.flatnonzero(Q("Q0"))
        return len(nz) == 1 and abs(Q("Q0").flat[nz[0]] - alpha) < 1e-9, (
            f"α = {alpha:.3f}, n_planning = 0: one episode left {len(nz)} nonzero values in your Q; expected one, α: "
            "rewards are 0 until the goal and max Q[s'] = 0 at a terminal s'")

    def spreads():
        k, want = np.count_nonzero(Q("Q2")), np.count_nonzero(array(ref, "Q2"))
        return k >= min(10, want), (f"after 2 episodes with n_planning = 50 your Q has {k} nonzero values, the "
                                    f"reference's {want}: replay n_planning stored (s, a) pairs after EVERY real step")

    def planning():
        length, steps = greedy_path_length(Q("Q"), env), array(got, "steps", shape=(15,))
        return length is not None and length <= shortest + 4 and np.all(steps >= shortest), (
            f"after 15 episodes your greedy path takes {length} steps (None: never reaches the goal), within "
            f"{shortest + 4} expected" + ("" if np.all(steps >= shortest) else f"; an episode of {int(steps.min())} steps"))
    return row_checks(f"the Dyna Maze from start cell {tuple(ref['start'])} (shortest path {shortest} steps), seed {ref['seed']}",
                      ("the Q-learning update (one episode, no planning)", 1, True, one_update),
                      ("planning spreads the reward after every real step", 1, True, spreads),
                      ("Dyna-Q with 50 planning steps: a near-shortest greedy path after 15 episodes", 1.5, True, planning))


# ---------------------------------------------------------------- q8: DAgger
@probe("q8_dagger", uses=["q5_cem"])  # the notebook's expert (section 7) plans with cem
def dagger_runs(ns, rng):
    """DAgger with the LQR expert on InvertedDoublePendulum (fit_policy spied) and with a toppling expert; section 7's
    pendulum run for seed 0 (the reference CEM in the notebook's expert), its policy exported on a (θ, θ̇) grid."""
    import numpy as np
    import torch
    from labkit import mbrl
    from labkit.mbrl.experts import LQRExpert, toppling_expert, uneven_seed
    from labkit.mbrl.policy_grid import grid_obs
    task, mlp = mbrl.MUJOCO_TASK, lambda h: torch.nn.Sequential(torch.nn.Linear(9, h), torch.nn.Tanh(), torch.nn.Linear(h, 1))
    lqr, seed = LQRExpert(task), int(rng.integers(0, 10_000))
    torch.manual_seed(seed)
    net = mlp(32)
    with Recorder(ns, {"fit_policy": training_call}) as rec:
        out = ns["dagger"](lqr, net, task, n_rounds=3, rollouts_per_round=2, rollout_steps=40, beta_rampdown=2,
                           fit_steps=150, seed=seed)
    push = float(rng.uniform(0.6, 1.0))  # a seed whose 3 episodes end at different steps:
    push_seed = uneven_seed(toppling_expert(push), task, 3, rng.integers(0, 10_000, 20), max_steps=30)
    pushed = ns["dagger"](toppling_expert(push), mlp(8), task, n_rounds=1, rollouts_per_round=3, rollout_steps=30,
                          beta_rampdown=1, fit_steps=2, seed=push_seed)
    test = mbrl.rollout(lqr, task, 2, seed=int(rng.integers(0, 10_000)), max_steps=40)
    with torch.no_grad():
        fit, on_test = net(f32(np.asarray(out["obs"], dtype=np.float32))), net(torch.as_tensor(test.obs[test.alive]))
    ev = {"seed": seed, "obs": out["obs"], "actions": out["actions"], "labels": [int(x) for x in out["labels"]],
          "push": push, "push_seed": push_seed, "push_obs": pushed["obs"], "fit": fit, "fits": rec.calls["fit_policy"],
          "policy": id(net), "test_obs": test.obs[test.alive], "on_test": on_test, "pendulum_grid": None,
          "missing": [k for k in ("expert", "make_policy", "DAGGER_ROUNDS", "POLICY_FIT_STEPS") if k not in ns]}
    if not ev["missing"]:
        torch.manual_seed(0)
        policy = ns["make_policy"]()
        ns["dagger"](ns["expert"], policy, mbrl.PENDULUM, ns["DAGGER_ROUNDS"], rollouts_per_round=2, rollout_steps=50,
                     beta_rampdown=2, fit_steps=ns["POLICY_FIT_STEPS"], seed=0)
        with torch.no_grad():
            ev["pendulum_grid"] = policy(torch.as_tensor(grid_obs()))
    return ev


@judge("q8_dagger")
def dagger_checks(got, ref, ctx):
    from labkit import mbrl
    from labkit.mbrl.experts import LQRExpert, step_errors, toppling_expert
    from labkit.mbrl.policy_grid import GRID, grid_policy
    task, seed = mbrl.MUJOCO_TASK, ref["seed"]
    lqr, zero_rows = LQRExpert(task), lambda x: np.all(np.abs(x) < 1e-12, axis=1)  # noqa: E731 — rollout's padding
    expert_run = mbrl.rollout(lqr, task, 2, seed=seed, max_steps=40)

    def data():  # the cumulative label counts, the labelled states, their labels
        counts, obs = ints(got, "labels"), array(got, "obs")
        if len(counts) != 3 or obs.ndim != 2 or obs.shape[1] != 9:
            raise Unusable(f"expected 3 cumulative label counts and (N, 9) states; got {counts} and shape {obs.shape}")
        return counts, obs, lambda: array(got, "actions", shape=(len(obs), 1))

    def round0():
        counts, obs, _ = data()
        return close({"v": obs[:counts[0]]}, {"v": expert_run.obs[expert_run.alive]}, "v", "round 0 (β = 1): the "
                     "expert's rollouts, every visited state", rtol=0, atol=1e-4, case=f"{case}, round 0", central=True,
                     describe=lambda idx: f"state {idx[0]} of round 0, component {idx[1]}")

    def labelled():
        counts, obs, actions = data()
        acts, padded, want = actions(), np.flatnonzero(zero_rows(obs)), lqr(obs)
        i = int(np.abs(acts - want).argmax())
        return first_problem((not len(padded), f"round {int(np.searchsorted(counts, padded[:1].sum(), side='right'))} "
                              f"holds {len(padded)} all-zero rows: the rollout pads episodes that ended early; label "
                              "traj.obs[traj.alive]"), (np.allclose(acts, want, atol=1e-4),
                             f"state {i}: your label {acts[i, 0]:.4g}, the expert's {want[i, 0]:.4g}"))

    def no_padding():
        traj = mbrl.rollout(toppling_expert(ref["push"]), task, 3, seed=ref["push_seed"], max_steps=30)
        want, mine = traj.obs[traj.alive], array(got, "push_obs")
        return mine.shape == want.shape and np.allclose(mine, want, atol=1e-4), (
            f"a round-0 expert that knocks the poles over (seed {ref['push_seed']}): its episodes end after "
            f"{traj.lengths.tolist()} steps, {len(want)} states; you labelled {len(mine)}"
            + (f", {int(zero_rows(mine).sum())} of them all zeros" if mine.ndim == 2 else "") + "; label traj.obs[traj.alive]")

    def cumulative():
        counts, obs, _ = data()
        return all(a < b for a, b in zip(counts, counts[1:])) and counts[-1] == len(obs), f"labels {counts}, {len(obs)} states"

    def learner_round():  # does each step of round 2 follow the expert's action? (MuJoCo replay)
        counts, obs, _ = data()
        seg = obs[counts[1]:counts[2]]
        errors = step_errors(task, lqr, seg)
        share = float(np.mean(errors < 1e-5)) if len(errors) else 1.0
        return len(seg) >= 5 and share < 0.5, f"round 2: {share:.0%} of its {len(seg)} steps follow the expert's action"

    def fitted():
        mse = lambda e: float(np.mean((array(e, "fit") - lqr(array(e, "obs"))) ** 2))  # noqa: E731
        test = lambda e: float(np.mean((array(e, "on_test") - lqr(array(ref, "test_obs"))) ** 2))  # noqa: E731
        return mse(got) <= max(3 * mse(ref), 1e-3) and test(got) <= max(3 * test(ref), 2e-3), (
            f"your policy's squared error to the expert {mse(got):.3g} on its data, {test(got):.3g} on expert test "
            f"states; the reference's {mse(ref):.3g} and {test(ref):.3g}")

    def distilled():
        if value(got, "pendulum_grid") is None:
            return False, f"the notebook's section-7 definitions {value(got, 'missing') or '?'} are missing (a cell raised)"
        seed_eval = int(ctx.rng("q8 rollouts").integers(0, 10_000))
        R = lambda p: mbrl.evaluate(p, n_episodes=10, seed=seed_eval).mean()  # noqa: E731
        mine = R(grid_policy(array(got, "pendulum_grid", shape=(GRID[0] * GRID[1], 1))))
        best, rand = R(grid_policy(array(ref, "pendulum_grid"))), R(mbrl.random_policy(seed=seed_eval))
        return (mine - rand) >= 0.8 * (best - rand), (f"section 7's run (seed 0, the reference CEM expert) in the grader's "
                                                      f"Pendulum-v1: yours {mine:.0f}, the reference's {best:.0f}, random "
                                                      f"{rand:.0f} (mean of 10 episodes)")
    case = f"InvertedDoublePendulum-v5, LQR expert, 3 rounds of 2 rollouts ≤ 40 steps, β_rampdown = 2, seed {seed}"
    return row_checks(case, ("round 0", 1, True, round0),
                      ("every visited state labelled by the expert, and only those", 1, True, labelled),
                      ("every visited state labelled, and only those (episodes that end early)", 1, True, no_padding),
                      ("labels: the cumulative number of labels after each round", .3, False, cumulative),
                      *fit_rows(got, "fit_policy", lambda: (lambda c, o, a: ((o, a()), c))(*data()), [150] * 3, "policy",
                                count=True),
                      ("from round β_rampdown on (β = 0) the learner drives", 1, True, learner_round),
                      ("the policy is fit to the aggregated data", .5, False, fitted),
                      ("the pendulum policy your dagger distils swings up in the grader's env", 1, False, distilled))
