"""Classic mistakes in lesson 04 (model-based RL and DAgger), each a small edit of the solution's exercise cells.

Each must cost only its own exercise (at most half its points, its message naming the grader-drawn case);
``public`` says whether the exercise's own ``check("…")`` flags it before submission.
"""

from mistakes.spec import Mistake

LESSON = "04_mbrl_dagger"

Q1, Q2, Q3, Q4, Q5, Q6, Q7, Q8 = (
    "q1_normalization_stats",
    "q2_dynamics_model",
    "q3_open_loop_rollout",
    "q4_random_shooting",
    "q5_cem",
    "q6_mbrl_loop",
    "q7_dyna_q",
    "q8_dagger",
)

DELTA_IS_NEXT_OBS = {Q1: [("delta = next_obs - obs", "delta = next_obs")]}
POPULATION_STD = {Q1: [('"input_std": inputs.std(0) + eps', '"input_std": inputs.std(0, correction=0) + eps')]}
LOSS_SUM = {
    Q2: [
        (
            "return ((self.normalized_delta(obs, act) - target) ** 2).mean()",
            "return ((self.normalized_delta(obs, act) - target) ** 2).sum()",
        )
    ]
}
KEEPS_WORST = {Q4: [("returns.argmax(dim=1)", "returns.argmin(dim=1)")]}
PLANNING_UPDATES_REAL_PAIR = {
    Q7: [
        (
            "Q[ps, pa] += alpha * (pr + gamma * Q[ps2].max() * (not pterm) - Q[ps, pa])",
            "Q[s, a] += alpha * (pr + gamma * Q[ps2].max() * (not pterm) - Q[s, a])",
        )
    ]
}
LAST_ROUND_ONLY = {
    Q8: [
        (
            "fit_policy(policy, np.concatenate(states), np.concatenate(labels), fit_steps,",
            "fit_policy(policy, states[-1], labels[-1], fit_steps,",
        )
    ]
}
NORMALISE_ONCE = {
    Q6: [
        ("        model.set_normalization(normalization_stats(*tensors))\n", ""),
        (
            "    refit(cfg.fit_steps_first)\n",
            "    model.set_normalization(normalization_stats(*[torch.as_tensor(np.array(x)) for x in (obs_d, act_d, "
            "next_d)]))\n"
            "    refit(cfg.fit_steps_first)\n",
        ),
    ]
}
REFIT_OFFSET = {Q6: [("if (n - cfg.n_random) % cfg.refit_every == 0:", "if n % cfg.refit_every == 0:")]}
SEEN_EVERY_STEP = {
    Q7: [
        (
            "            if (s, a) not in model:\n                seen.append((s, a))\n",
            "            seen.append((s, a))\n",
        )
    ]
}

MISTAKES = [
    Mistake(
        "delta_is_next_obs",
        DELTA_IS_NEXT_OBS,
        case=("random transitions",),
        why="the target statistics of next_obs instead of the change next_obs − obs",
    ),
    Mistake(
        "population_std",
        POPULATION_STD,
        case=("random transitions",),
        why="std without Bessel's correction (the card asks for torch's default)",
    ),
    Mistake(
        "stats_without_eps",
        {
            Q1: [
                ('"input_std": inputs.std(0) + eps', '"input_std": inputs.std(0)'),
                ('"delta_std": delta.std(0) + eps', '"delta_std": delta.std(0)'),
            ]
        },
        case=("next_obs = obs",),
        why="no eps added to the stds: a constant column divides by zero",
    ),
    Mistake(
        "forward_forgets_obs",
        {
            Q2: [
                (
                    "return obs + self.delta_mean + self.delta_std * self.normalized_delta(obs, act)",
                    "return self.delta_mean + self.delta_std * self.normalized_delta(obs, act)",
                )
            ]
        },
        case=("random transitions",),
        why="forward returns the predicted change, not the next observation",
    ),
    Mistake(
        "input_not_normalised",
        {
            Q2: [
                (
                    "self.net((torch.cat([obs, act], dim=-1) - self.input_mean) / self.input_std)",
                    "self.net(torch.cat([obs, act], dim=-1))",
                )
            ]
        },
        case=("random transitions",),
        why="the network sees the raw input [obs, act]",
    ),
    Mistake(
        "loss_unnormalised_target",
        {Q2: [("target = (next_obs - obs - self.delta_mean) / self.delta_std", "target = next_obs - obs")]},
        case=("random transitions",),
        why="the loss compares the normalised prediction with the raw change",
    ),
    Mistake("loss_sum", LOSS_SUM, case=("random transitions",), why="sum instead of mean in the loss"),
    Mistake(
        "rollout_drops_obs0",
        {Q3: [("return torch.stack(states, dim=1)", "return torch.stack(states[1:], dim=1)")]},
        case=("pendulum starts",),
        why="the trajectory misses obs0 (H states instead of H + 1)",
    ),
    Mistake(
        "rollout_always_from_obs0",
        {Q3: [("states.append(dynamics(states[-1], actions[:, t]))", "states.append(dynamics(obs0, actions[:, t]))")]},
        case=("pendulum starts",),
        why="every prediction starts again from obs0: one-step, not open-loop",
    ),
    Mistake("rs_keeps_worst", KEEPS_WORST, case=("grader states",), why="argmin instead of argmax: the worst sequence"),
    Mistake(
        "rs_rewards_next_states",
        {Q4: [("returns = reward_fn(states[:, :-1], flat)", "returns = reward_fn(states[:, 1:], flat)")]},
        case=("grader states",),
        why="off by one: rewards of (s_{t+1}, a_t) instead of (s_t, a_t)",
    ),
    Mistake(
        "rs_last_action",
        {Q4: [("return candidates[returns.argmax(dim=1), 0]", "return candidates[returns.argmax(dim=1), -1]")]},
        case=("grader states",),
        why="returns the last action of the best sequence, not the first",
    ),
    Mistake(
        "rs_per_start_draws",
        {
            Q4: [
                (
                    "torch.rand(n_candidates, horizon, act_dim, generator=generator)",
                    "torch.rand(B, n_candidates, horizon, act_dim, generator=generator)",
                ),
                (
                    "flat = candidates.expand(B, -1, -1, -1).reshape(B * n_candidates, horizon, act_dim)",
                    "flat = candidates.reshape(B * n_candidates, horizon, act_dim)",
                ),
                (
                    "return candidates[returns.argmax(dim=1), 0]",
                    "return candidates[torch.arange(B), returns.argmax(dim=1), 0]",
                ),
            ]
        },
        case=("grader states",),
        why="a separate draw per start: no common random numbers",
    ),
    Mistake(
        "cem_std_never_refit",
        {Q5: [("        std = alpha * std + (1 - alpha) * elites.std(dim=1)\n", "")]},
        case=("elites",),
        why="the standard deviation is never refit to the elites",
    ),
    Mistake(
        "cem_alpha_swapped",
        {
            Q5: [
                (
                    "mean = alpha * mean + (1 - alpha) * elites.mean(dim=1)",
                    "mean = (1 - alpha) * mean + alpha * elites.mean(dim=1)",
                )
            ]
        },
        case=("elites",),
        why="the smoothing weights swapped: the mean barely moves toward the elites",
    ),
    Mistake(
        "cem_worst_elites",
        {Q5: [("returns.topk(n_elites, dim=1)", "returns.topk(n_elites, dim=1, largest=False)")]},
        case=("elites",),
        why="the elites are the worst candidates",
    ),
    Mistake(
        "mbrl_no_aggregation",
        {
            Q6: [
                (
                    "tensors = [torch.as_tensor(np.array(x)) for x in (obs_d, act_d, next_d)]",
                    "tensors = [torch.as_tensor(np.array(x[:cfg.n_random])) for x in (obs_d, act_d, next_d)]",
                )
            ]
        },
        case=("n_random",),
        why="every refit uses the random data only: the on-policy data are never aggregated",
    ),
    Mistake(
        "mbrl_normalise_once",
        NORMALISE_ONCE,
        case=("n_random",),
        why="the normalisation statistics are computed once, never recomputed at a refit",
    ),
    Mistake(
        "mbrl_stores_next_as_obs",
        {
            Q6: [
                (
                    "obs_d.append(obs), act_d.append(action.astype(np.float32)), next_d.append(next_obs)\n"
                    "        obs = next_obs\n",
                    "obs = next_obs\n"
                    "        obs_d.append(obs), act_d.append(action.astype(np.float32)), next_d.append(next_obs)\n",
                )
            ]
        },
        case=("n_random",),
        why="the observation is advanced before the transition is stored",
    ),
    Mistake(
        "mbrl_refit_offset",
        REFIT_OFFSET,
        case=("n_random",),
        why="refits when n % refit_every == 0, not refit_every steps after the random phase (the same with the "
        "defaults 20, 20)",
    ),
    Mistake(
        "mbrl_refit_by_size_ok",
        {
            Q6: [
                (
                    "if (n - cfg.n_random) % cfg.refit_every == 0:",
                    "if (len(obs_d) - cfg.n_random) % cfg.refit_every == 0:",
                )
            ]
        },
        expect={Q6: 3},
        public=False,
        why="counts the steps since the random phase by D's size: an equivalent rewrite, full marks",
    ),
    Mistake(
        "mbrl_no_clip",
        {
            Q6: [
                (
                    "action = np.clip(np.asarray(policy(obs[None])[0]), env.action_space.low, env.action_space.high)",
                    "action = np.asarray(policy(obs[None])[0])",
                )
            ]
        },
        case=("n_random",),
        public=False,
        why="the planner's action is executed and stored unclipped",
    ),
    Mistake(
        "mbrl_reset_same_seed",
        {Q6: [("obs, _ = env.reset(seed=seed + 1_000_000 + episodes)", "obs, _ = env.reset(seed=seed + 1_000_000)")]},
        case=("n_random",),
        public=False,
        why="every episode restarts from the same reset seed instead of seed + 1_000_000 + episodes finished",
    ),
    Mistake(
        "dyna_seen_every_step",
        SEEN_EVERY_STEP,
        case=("uniform",),
        why="appends the pair at every real step, so planning favours the pairs visited most often",
    ),
    Mistake(
        "dyna_draw_from_model_keys_ok",
        {Q7: [("ps, pa = seen[rng.integers(len(seen))]", "ps, pa = list(model)[rng.integers(len(model))]")]},
        expect={Q7: 2},
        public=False,
        why="draws from the model's keys (one per distinct pair): an equivalent rewrite, full marks",
    ),
    Mistake(
        "dyna_planning_updates_real_pair",
        PLANNING_UPDATES_REAL_PAIR,
        case=("dyna maze",),
        why="planning writes the replayed update into Q[s, a] of the real step",
    ),
    Mistake(
        "dyna_no_planning",
        {
            Q7: [
                (
                    "            for _ in range(n_planning):\n"
                    "                ps, pa = seen[rng.integers(len(seen))]\n"
                    "                pr, ps2, pterm = model[ps, pa]\n"
                    "                Q[ps, pa] += alpha * (pr + gamma * Q[ps2].max() * (not pterm) - Q[ps, pa])\n",
                    "",
                )
            ]
        },
        case=("dyna maze",),
        why="plain Q-learning: the planning updates are never written",
    ),
    Mistake(
        "dyna_alpha_fixed",
        {
            Q7: [
                (
                    "Q[s, a] += alpha * (r + gamma * Q[s2].max() * (not terminated) - Q[s, a])",
                    "Q[s, a] += 0.1 * (r + gamma * Q[s2].max() * (not terminated) - Q[s, a])",
                )
            ]
        },
        case=("dyna maze",),
        why="the real update ignores the alpha argument",
    ),
    Mistake(
        "dagger_last_round_only",
        LAST_ROUND_ONLY,
        case=("round",),
        why="each round fits the policy on that round's data only: no aggregation",
    ),
    Mistake(
        "dagger_labels_executed_actions",
        {
            Q8: [
                (
                    "labels.append(np.asarray(expert(visited), dtype=np.float32))",
                    "labels.append(np.asarray(traj.actions[traj.alive], dtype=np.float32))",
                )
            ]
        },
        case=("expert",),
        why="labels are the executed (mixture) actions, not the expert's",
    ),
    Mistake(
        "dagger_beta_never_decays",
        {Q8: [("beta = min(1.0, max(0.0, (beta_rampdown - r) / beta_rampdown))", "beta = 1.0")]},
        case=("round 2",),
        why="β stays 1: behavioural cloning, the learner never drives",
    ),
    Mistake(
        "dagger_beta_all_or_nothing",
        {
            Q8: [
                (
                    "beta = min(1.0, max(0.0, (beta_rampdown - r) / beta_rampdown))",
                    "beta = 1.0 if r < beta_rampdown else 0.0",
                )
            ]
        },
        case=("round 1",),
        public=False,
        why="β falls from 1 to 0 at β_rampdown instead of linearly: round 1 is all expert",
    ),
    Mistake(
        "dyna_steps_from_one",
        {Q7: [("done, n = False, 0", "done, n = False, 1")]},
        case=("real steps",),
        why="each episode's step counter starts at 1: the returned steps (the learning curve) are one too many",
    ),
    Mistake(
        "dagger_labels_padding",
        {Q8: [("visited = traj.obs[traj.alive]", "visited = traj.obs.reshape(-1, traj.obs.shape[-1])")]},
        case=("round",),
        why="labels the rollout's zero padding after episodes that ended",
    ),
    Mistake(
        "dagger_alive_per_episode_ok",
        {
            Q8: [
                (
                    "visited = traj.obs[traj.alive]",
                    "visited = np.concatenate([o[a] for o, a in zip(traj.obs, traj.alive)])",
                )
            ]
        },
        expect={Q8: 3},
        public=False,
        why="the visited states episode by episode: an equivalent rewrite, full marks",
    ),
    Mistake(
        "std_and_dyna",
        {**POPULATION_STD, **PLANNING_UPDATES_REAL_PAIR},
        case=(),
        why="two independent mistakes: population std (q1) and planning into the real pair (q7)",
    ),
    Mistake(
        "worst_and_last_round",
        {**KEEPS_WORST, **LAST_ROUND_ONLY},
        case=(),
        why="two independent mistakes: random shooting keeps the worst (q4), DAgger fits the last round (q8)",
    ),
    Mistake(
        "sum_and_normalise_once",
        {**LOSS_SUM, **NORMALISE_ONCE},
        case=(),
        why="two independent mistakes: summed loss (q2) and normalisation never recomputed (q6)",
    ),
]
