"""Public checks of lesson 04 (model-based RL and DAgger): fast, fixed inputs, hints that teach.

They run in the student's kernel and prove nothing; the hidden checks at grading use other inputs,
the true pendulum dynamics, and roll trained artefacts out in the grader's own environments.
Planners are checked on a 1-D toy, s' = s + a with reward −(s + a)², whose best first action is −s.
"""

from labkit.selfcheck import expect, public_check


def _integrator(s, a):
    return s + a


def _next_state_cost(s, a):
    return -((s + a) ** 2).sum(-1)


def _shape(got, shape, what):
    import torch

    expect(isinstance(got, torch.Tensor), f"{what} must return a torch.Tensor (got {type(got).__name__})")
    expect(tuple(got.shape) == tuple(shape), f"{what}: expected shape {tuple(shape)}, got {tuple(got.shape)}")


@public_check("q1_normalization_stats")
def stats_of_two_transitions(ns):
    """statistics of two hand-made transitions"""
    import torch

    obs, act, nxt = (
        torch.tensor([[0.0, 0.0], [2.0, 4.0]]),
        torch.tensor([[1.0], [3.0]]),
        torch.tensor([[1.0, 1.0], [2.0, 4.0]]),
    )
    got = ns["normalization_stats"](obs, act, nxt)
    expect(
        isinstance(got, dict) and {"input_mean", "input_std", "delta_mean", "delta_std"} <= set(got),
        "return a dict with the keys input_mean, input_std, delta_mean, delta_std",
    )
    _shape(got["input_mean"], (3,), "input_mean")
    _shape(got["delta_std"], (2,), "delta_std")
    expect(
        torch.allclose(got["input_mean"], torch.tensor([1.0, 2.0, 2.0])),
        "input_mean is the column mean of [obs, actions]",
    )
    expect(torch.allclose(got["delta_mean"], torch.tensor([0.5, 0.5])), "the targets are next_obs − obs, not next_obs")
    expect(
        torch.allclose(got["input_std"], torch.tensor([2**0.5, 8**0.5, 2**0.5]), atol=1e-5),
        "use torch's default (Bessel-corrected) std per column, plus eps",
    )


@public_check("q2_dynamics_model")
def zero_network_predicts_the_mean_change(ns):
    """with a zero output layer the model predicts obs + delta_mean, and its loss is 0 there"""
    import torch

    model = ns["DynamicsModel"](obs_dim=2, act_dim=1, hidden=8)
    model.set_normalization(
        {
            "input_mean": torch.zeros(3),
            "input_std": torch.ones(3),
            "delta_mean": torch.tensor([0.5, -1.0]),
            "delta_std": torch.tensor([2.0, 3.0]),
        }
    )
    obs, act = torch.randn(5, 2), torch.randn(5, 1)
    with torch.no_grad():  # no autograd in a check (and no "requires_grad to scalar" warning from float())
        model.net[-1].weight.zero_(), model.net[-1].bias.zero_()
        pred = model(obs, act)
        loss, off = model.loss(obs, act, pred), model.loss(obs, act, pred + torch.tensor([2.0, 0.0]))
    _shape(pred, (5, 2), "forward")
    expect(
        torch.allclose(pred, obs + torch.tensor([0.5, -1.0])),
        "forward = obs + delta_mean + delta_std * normalized_delta",
    )
    _shape(loss, (), "loss")
    expect(
        abs(float(loss)) < 1e-10, "the loss compares normalized_delta with (next_obs − obs − delta_mean) / delta_std"
    )
    expect(
        abs(float(off) - 0.5) < 1e-5,
        "a target off by one delta_std in one of two dimensions must give a loss of 0.5: average the squares "
        "over the batch and the dimensions, in normalised units",
    )


@public_check("q2_dynamics_model")
def network_sees_the_normalised_input(ns):
    """normalized_delta feeds the NORMALISED input to the network"""
    import torch

    model = ns["DynamicsModel"](obs_dim=2, act_dim=1, hidden=8)
    mean, std = torch.tensor([1.0, -2.0, 0.5]), torch.tensor([2.0, 0.5, 4.0])
    model.set_normalization(
        {"input_mean": mean, "input_std": std, "delta_mean": torch.zeros(2), "delta_std": torch.ones(2)}
    )
    obs, act = torch.randn(4, 2), torch.randn(4, 1)
    with torch.no_grad():
        got, want = model.normalized_delta(obs, act), model.net((torch.cat([obs, act], -1) - mean) / std)
    _shape(got, (4, 2), "normalized_delta")
    expect(
        torch.allclose(got, want, atol=1e-6),
        "with input_mean ≠ 0 and input_std ≠ 1 the network must see "
        "([obs, act] − input_mean) / input_std, not the raw input",
    )


@public_check("q3_open_loop_rollout")
def integrator_rollout(ns):
    """s' = s + a rolled out open loop: cumulative sums of the actions"""
    import torch

    obs0, actions = torch.tensor([[1.0], [0.0]]), torch.ones(2, 4, 1)
    got = ns["open_loop_rollout"](_integrator, obs0, actions)
    _shape(got, (2, 5, 1), "open_loop_rollout")
    expect(torch.allclose(got[:, 0], obs0), "the first state of the trajectory is obs0 itself")
    expect(torch.allclose(got[0, :, 0], torch.tensor([1.0, 2, 3, 4, 5])), "feed each prediction back into dynamics")


def _planner_checks(ns, name, **kwargs):
    import torch

    planner, low, high = ns[name], torch.tensor([-1.0]), torch.tensor([1.0])
    obs = torch.tensor([[0.6], [-0.3], [3.0]])
    got = planner(
        obs,
        _integrator,
        _next_state_cost,
        horizon=1,
        low=low,
        high=high,
        generator=torch.Generator().manual_seed(0),
        **kwargs,
    )
    _shape(got, (3, 1), name)
    expect(bool(((got >= low) & (got <= high)).all()), "actions must stay inside [low, high]")
    expect(
        torch.allclose(got[:2, 0], torch.tensor([-0.6, 0.3]), atol=0.08),
        "on s' = s + a with reward −(s + a)² the best first action is −s: pick the candidate with the "
        "highest predicted return (sum of reward_fn along the rollout)",
    )
    expect(float(got[2, 0]) < -0.9, "from s = 3 the best action is the lower bound −1")
    alone = planner(
        obs[1:2],
        _integrator,
        _next_state_cost,
        horizon=1,
        low=low,
        high=high,
        generator=torch.Generator().manual_seed(0),
        **kwargs,
    )
    expect(
        torch.allclose(alone[0], got[1]),
        "the plan of a state must not depend on the other states in the batch: "
        "draw ONE (n_candidates, horizon, act_dim) tensor per call/iteration and share it across the batch",
    )
    two = planner(
        torch.tensor([[0.6]]),
        _integrator,
        _next_state_cost,
        horizon=2,
        low=low,
        high=high,
        generator=torch.Generator().manual_seed(1),
        **kwargs,
    )
    expect(
        abs(float(two[0, 0]) + 0.6) < 0.25,
        "horizon 2 on the toy: the best sequence is (−s, 0), so return its FIRST "
        "action (about −0.6 from s = 0.6), scored by the sum of both steps' rewards",
    )


@public_check("q4_random_shooting")
def random_shooting_on_a_toy(ns):
    """random shooting finds a = −s on a 1-D toy, in bounds, batch-independent"""
    _planner_checks(ns, "random_shooting", n_candidates=400)


@public_check("q5_cem")
def cem_on_a_toy(ns):
    """CEM finds a = −s on a 1-D toy, in bounds, batch-independent"""
    _planner_checks(ns, "cem", n_candidates=64, n_elites=8, n_iters=5, alpha=0.1)


@public_check("q5_cem")
def cem_narrows_its_distribution(ns):
    """CEM refits mean AND std to the elites: the second iteration samples a narrower cloud"""
    import torch

    tried = []

    def recording(s, a):
        tried.append(a.detach().clone())
        return _integrator(s, a)

    ns["cem"](
        torch.tensor([[0.5]]),
        recording,
        _next_state_cost,
        horizon=1,
        n_candidates=100,
        n_elites=10,
        n_iters=2,
        alpha=0.0,
        low=torch.tensor([-2.0]),
        high=torch.tensor([2.0]),
        generator=torch.Generator().manual_seed(0),
    )
    expect(
        len(tried) == 2 and all(t.numel() == 100 for t in tried),
        "with horizon 1 and 2 iterations, dynamics should be called twice, each time on all 100 candidates at once",
    )
    first, second = tried[0].std(), tried[1].std()
    expect(
        second < 0.5 * first,
        f"the candidates' spread went from {float(first):.2f} (iteration 1) to "
        f"{float(second):.2f} (iteration 2): after each iteration refit the std (as well as the mean) to the elites",
    )


@public_check("q6_mbrl_loop")
def tiny_loop(ns):
    """a 20-step run with a planner that always answers 0.5"""
    import numpy as np
    import torch

    from labkit import mbrl

    cfg = ns["MBRLConfig"](n_random=10, n_steps=20, refit_every=5, fit_steps_first=5, fit_steps=2, batch_size=8)
    out = ns["mbrl_loop"](lambda obs, model: torch.full((len(obs), 1), 0.5), cfg, seed=3)
    expect(
        isinstance(out, dict) and {"model", "obs", "actions", "next_obs", "curve"} <= set(out),
        "return a dict with model, obs, actions, next_obs and curve",
    )
    expect(
        np.shape(out["obs"]) == (20, 3) and np.shape(out["actions"]) == (20, 1),
        "D holds cfg.n_steps transitions in all: cfg.n_random random ones, then one per planned step",
    )
    expect(np.allclose(np.asarray(out["actions"])[10:], 0.5), "after the random phase execute the planner's action")
    pred = mbrl.pendulum_dynamics(torch.as_tensor(out["obs"]), torch.as_tensor(out["actions"])).numpy()
    expect(
        np.allclose(pred, out["next_obs"], atol=1e-4), "store (obs, action, next obs) of the real env steps, in order"
    )


@public_check("q6_mbrl_loop")
def loop_refits_on_all_data(ns):
    """every refit, refit_every steps after the random phase, renormalises from ALL of D and fits on ALL of D"""
    import numpy as np
    import torch

    fitted, normalised = [], []
    fit_model, Model = ns["fit_model"], ns["DynamicsModel"]

    def watched_fit(model, obs, *args, **kwargs):
        fitted.append(len(obs))
        return fit_model(model, obs, *args, **kwargs)

    class WatchedModel(Model):
        def set_normalization(self, stats):
            normalised.append(float(torch.as_tensor(stats["input_mean"])[0]))
            return super().set_normalization(stats)

    # n_random = 12 is not a multiple of refit_every = 5: refits after steps 17 and 22, not 15 and 20
    cfg = ns["MBRLConfig"](n_random=12, n_steps=22, refit_every=5, fit_steps_first=5, fit_steps=2, batch_size=8)
    ns["fit_model"], ns["DynamicsModel"] = watched_fit, WatchedModel
    try:
        out = ns["mbrl_loop"](lambda obs, model: torch.full((len(obs), 1), 0.5), cfg, seed=3)
    finally:
        ns["fit_model"], ns["DynamicsModel"] = fit_model, Model
    expect(
        fitted == [12, 17, 22],
        f"n_random = 12, refit_every = 5: fit_model saw {fitted} transitions; expected "
        "[12, 17, 22]: the first fit on the cfg.n_random random ones, then a refit whenever (n − cfg.n_random) % "
        "cfg.refit_every == 0 (every refit_every steps AFTER the random phase), each on ALL of D so far (Alg. 5)",
    )

    def first(m):
        return float(np.mean(np.asarray(out["obs"])[:m, 0]))

    expect(
        len(normalised) == 3 and all(abs(v - first(m)) < 1e-4 for v, m in zip(normalised, [12, 17, 22])),
        f"set_normalization was called {len(normalised)} time(s); expected before each of the 3 fits, with the "
        "statistics of all of D at that moment (recompute normalization_stats at every refit)",
    )


@public_check("q7_dyna_q")
def one_episode_without_planning(ns):
    """one episode of plain Q-learning changes exactly one Q value"""
    import numpy as np

    from labkit.mbrl.dyna import DynaMazeEnv

    Q, steps = ns["dyna_q"](DynaMazeEnv(), n_planning=0, n_episodes=1, alpha=0.3, seed=0)
    expect(
        np.shape(Q) == (54, 4) and np.shape(steps) == (1,),
        "return Q (n_states, n_actions) and one step count per episode",
    )
    nonzero = np.flatnonzero(Q)
    expect(
        len(nonzero) == 1 and abs(Q.flat[nonzero[0]] - 0.3) < 1e-12,
        "rewards are 0 until the goal, so after one episode with alpha = 0.3 only the last step's Q is α·1: update "
        "Q[s, a] += α (r + γ max Q[s'] − Q[s, a]) with the alpha argument, and max Q[s'] = 0 for a terminal s'",
    )


@public_check("q7_dyna_q")
def planning_spreads_the_reward(ns):
    """with 5 planning steps per real step, two episodes spread the reward over many (s, a) pairs"""
    import numpy as np

    from labkit.mbrl.dyna import DynaMazeEnv

    Q0, _ = ns["dyna_q"](DynaMazeEnv(), n_planning=0, n_episodes=2, seed=0)
    Q5, _ = ns["dyna_q"](DynaMazeEnv(), n_planning=5, n_episodes=2, seed=0)
    expect(
        np.count_nonzero(Q5) >= max(6, 2 * np.count_nonzero(Q0)),
        f"after 2 episodes your Q has {np.count_nonzero(Q5)} nonzero values with planning and {np.count_nonzero(Q0)} "
        "without: after EVERY real step replay n_planning stored (s, a) pairs, each updating its own Q[s, a] with "
        "its stored (r, s', terminated)",
    )
    expect(
        Q5.max() > Q0.max() + 1e-6,
        f"the largest Q value is {Q5.max():.3f} with planning and {Q0.max():.3f} without: "
        "planning replays the stored step into the goal too, so that pair's Q[s, a] must move further towards r = 1; "
        "each planning update changes the Q of the REPLAYED pair (not of the real step)",
    )


@public_check("q7_dyna_q")
def planning_draws_pairs_uniformly(ns):
    """planning replays every stored (s, a) equally often, however often the real steps visited it"""
    import numpy as np

    from labkit.mbrl.dyna import PricedMazeEnv, planning_replays, uniform_replays

    # every (s, a) pays its own reward and gamma = 0: each update moves Q[s, a] a fraction alpha towards its price,
    # so how often each pair was updated (real steps + planning) can be read off Q
    prices = np.random.default_rng(0).uniform(1, 2, (54, 4))
    env = PricedMazeEnv(prices, max_episode_steps=100)
    Q, _ = ns["dyna_q"](env, n_planning=10, n_episodes=1, alpha=0.01, gamma=0.0, seed=1)
    picks = planning_replays(Q, env.visits, prices, 0.01)
    mean, var = uniform_replays(env.visits, 10, prices.shape)
    z = np.where(mean >= 5, np.abs(picks - mean) / np.sqrt(np.maximum(var, 1e-12)), 0.0)
    s, a = np.unravel_index(int(np.nanargmax(z)), z.shape)
    expect(
        np.nanmax(z) <= 6,
        f"pair (s, a) = ({s}, {a}) was visited {env.visits.count((s, a))} times and replayed "
        f"{picks[s, a]:.0f} times by planning; uniform draws over the distinct pairs seen so far replay it "
        f"{mean[s, a]:.1f} ± {np.sqrt(var[s, a]):.1f} times: draw each stored pair equally often (keep one list of "
        "distinct pairs, or draw from the model's keys), not one entry per real step",
    )


@public_check("q8_dagger")
def dagger_with_a_linear_expert(ns):
    """two short rounds with a linear expert on Pendulum"""
    import numpy as np
    import torch

    def linear_expert(obs):
        return np.clip(-2.0 * obs[:, 1:2] - 0.5 * obs[:, 2:3], -2, 2).astype(np.float32)

    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(3, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1))
    out = ns["dagger"](
        linear_expert,
        net,
        "Pendulum-v1",
        n_rounds=2,
        rollouts_per_round=2,
        rollout_steps=5,
        beta_rampdown=1,
        fit_steps=3,
        seed=0,
    )
    expect(
        isinstance(out, dict) and list(out.get("labels", [])) == [10, 20],
        "labels = cumulative label counts per round: 2 rollouts × 5 steps per round → [10, 20]",
    )
    expect(
        np.shape(out["obs"]) == (20, 3) and np.allclose(out["actions"], linear_expert(np.asarray(out["obs"]))),
        "label EVERY visited state with the expert, whoever drove, and aggregate over rounds",
    )
    from labkit import mbrl

    obs = torch.as_tensor(np.asarray(out["obs"], dtype=np.float32))
    follows = [
        torch.allclose(
            mbrl.pendulum_dynamics(obs[t : t + 1], torch.as_tensor(linear_expert(obs[t : t + 1].numpy()))),
            obs[t + 1 : t + 2],
            atol=1e-4,
        )
        for e in (10, 15)
        for t in range(e, e + 4)
    ]
    expect(
        not all(follows),
        "round 1 ≥ beta_rampdown = 1 has β = 0, yet every step of it follows the expert's action: "
        "from round beta_rampdown on the learner's actions are executed (the expert only labels)",
    )


@public_check("q8_dagger")
def dagger_aggregates_and_skips_padding(ns):
    """MuJoCo episodes that end early: label only real states, refit on everything so far"""
    import numpy as np
    import torch

    from labkit import mbrl

    def pushing_expert(obs):  # falls within about 5 steps
        return np.full((len(obs), 1), 0.5, dtype=np.float32)

    fitted, fit_policy = [], ns["fit_policy"]

    def watched_fit(policy, obs, *args, **kwargs):
        fitted.append(len(obs))
        return fit_policy(policy, obs, *args, **kwargs)

    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(9, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1))
    ns["fit_policy"] = watched_fit
    try:
        out = ns["dagger"](
            pushing_expert,
            net,
            mbrl.MUJOCO_TASK,
            n_rounds=2,
            rollouts_per_round=2,
            rollout_steps=30,
            beta_rampdown=2,
            fit_steps=2,
            seed=0,
        )
    finally:
        ns["fit_policy"] = fit_policy
    lengths = mbrl.rollout(pushing_expert, mbrl.MUJOCO_TASK, 2, seed=0, max_steps=30).lengths
    obs = np.asarray(out["obs"])
    expect(
        not np.any(np.all(obs == 0, axis=1)) and out["labels"][0] == int(lengths.sum()),
        f"round 0's two expert episodes last {lengths.tolist()} steps, yet you labelled {out['labels'][0]} states "
        "(some of them all zeros): mbrl.rollout pads ended episodes with zeros; label only traj.obs[traj.alive]",
    )
    expect(
        fitted == list(out["labels"]),
        f"fit_policy saw {fitted} states for labels {list(out['labels'])}: after "
        "every round refit on ALL states labelled so far (aggregation is what makes DAgger work)",
    )


@public_check("q1_normalization_stats")
def eps_on_every_std(ns):
    """a constant column's std is eps (added to every std, not a floor)"""
    import torch

    obs = torch.zeros(4, 2)
    nxt = torch.tensor([[0.0, 0.0], [0.0, 1e-6], [0.0, 0.0], [0.0, 1e-6]])
    got = ns["normalization_stats"](obs, torch.ones(4, 1), nxt, eps=1e-3)
    std = got["delta_std"]
    expect(
        abs(float(std[0]) - 1e-3) < 1e-7,
        f"delta_std of a column that never moves, eps = 1e-3: yours {float(std[0]):.3g}, expected eps itself "
        "(a std of 0 would divide by zero)",
    )
    expect(
        abs(float(std[1]) - (1e-3 + 1e-6 * (1 / 3) ** 0.5)) < 1e-8,
        "add eps to every std, even one that is not zero (eps is not a lower bound)",
    )


@public_check("q7_dyna_q")
def steps_count_the_real_steps(ns):
    """steps[i] is the number of env.step calls of episode i"""
    from labkit.mbrl.dyna import DynaMazeEnv

    calls = []

    class Counting(DynaMazeEnv):
        def reset(self, **kw):
            calls.append(0)
            return super().reset(**kw)

        def step(self, action):
            calls[-1] += 1
            return super().step(action)

    _, steps = ns["dyna_q"](Counting(), n_planning=0, n_episodes=2, alpha=0.3, seed=1)
    expect(
        list(map(int, steps)) == calls,
        f"your steps {list(map(int, steps))}, but the episodes took {calls} env.step calls",
    )
