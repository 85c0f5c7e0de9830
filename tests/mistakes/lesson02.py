"""Classic mistakes of lesson 02 (imitation learning of a humanoid walk), as small edits of the
solution's exercise cells.

One mistake each (what students really write), plus three variants with two independent mistakes in
two exercises. ``case`` words are what the broken exercise's hidden-check message must name. Several
q1-q3 mistakes spoil the notebook's own trained gait (an output activation, no zero_grad, no 2π): q4
must still keep full marks, judged on the stand-in network, with a note about the notebook's own gait.
"""

from mistakes.spec import Mistake

LESSON = "02_imitation_walking"

L1 = "torch.nn.Linear(n_inputs, 75), torch.nn.LeakyReLU(0.01),"
L2 = "torch.nn.Linear(75, 50), torch.nn.LeakyReLU(0.01),"
OUT = "torch.nn.Linear(50, 20))"
SCHED = "        if schedule is not None:\n            schedule.step()\n"
LOSS = "        loss = torch.mean((net(inputs) - targets) ** 2)"
CAT = "torch.cat([torch.sin(angle), torch.cos(angle)], dim=1)"
ANGLE = "    angle = 2 * math.pi * t[:, None] * k / period"
GAIT = "(lesson_net(x) * q_std + q_mean)"
ROUND = "        for push in round_pushes:\n"
LABEL = "            data_labels.append(expert_labels(w.steps, w.obs, stabilized))"
REFIT = "        policy = clone_expert(np.concatenate(data_obs), np.concatenate(data_labels), epochs, seed)\n"
START = "    data_obs, data_labels = [np.asarray(obs)], [np.asarray(labels)]\n"
SEED = "    torch.manual_seed(seed)\n"
STATS = "    mean, std = y.mean(0), y.std(0).clamp_min(1e-3)"

RELU = {"q1_gait_net": [(L1, L1.replace("LeakyReLU(0.01)", "ReLU()")), (L2, L2.replace("LeakyReLU(0.01)", "ReLU()"))]}
COS_SIN = {"q3_phase_features": [(CAT, "torch.cat([torch.cos(angle), torch.sin(angle)], dim=1)")]}
NO_STEP = {"q2_fit_gait": [(SCHED, "")]}
NO_DENORM = {"q4_walking_gait": [(GAIT, "lesson_net(x)")]}
NO_ZERO = {"q2_fit_gait": [("        optimizer.zero_grad()\n", "")]}
NO_2PI = {"q3_phase_features": [(ANGLE, "    angle = t[:, None] * k / period")]}

MISTAKES = [
    # q1: the network
    Mistake("net_relu", RELU, case=("grader-drawn weights",), why="ReLU instead of LeakyReLU(0.01)"),
    Mistake(
        "net_output_activation",
        {"q1_gait_net": [(OUT, "torch.nn.Linear(50, 20), torch.nn.LeakyReLU(0.01))")]},
        case=("grader-drawn weights",),
        why="an activation after the output layer (the own gait falls)",
    ),
    Mistake(
        "net_sizes_swapped",
        {
            "q1_gait_net": [
                ("torch.nn.Linear(n_inputs, 75)", "torch.nn.Linear(n_inputs, 50)"),
                ("torch.nn.Linear(75, 50)", "torch.nn.Linear(50, 75)"),
                (OUT, "torch.nn.Linear(75, 20))"),
            ]
        },
        case=("parameter shapes",),
        why="hidden widths 50 then 75 instead of 75 then 50",
    ),
    # q2: the training loop
    Mistake(
        "fit_schedule_never_stepped",
        NO_STEP,
        case=("cosine", "epoch"),
        why="builds CosineAnnealingLR but never calls schedule.step(): the learning rate stays at lr",
    ),
    Mistake("fit_no_zero_grad", NO_ZERO, case=("MSE",), why="never zeroes the gradients: they accumulate"),
    Mistake(
        "fit_always_cosine",
        {
            "q2_fit_gait": [
                ("eta_min=final_lr)\n                if final_lr is not None else None)", "eta_min=final_lr or 0.0))")
            ]
        },
        case=("constant",),
        why="a cosine schedule even when final_lr is None (down to 0)",
    ),
    Mistake(
        "fit_mse_loss_rewrite",
        {"q2_fit_gait": [(LOSS, "        loss = torch.nn.functional.mse_loss(net(inputs), targets)")]},
        expect={"q2_fit_gait": 3},
        public=False,
        why="torch's mse_loss (mean reduction) for the mean squared error: full marks",
    ),
    Mistake(
        "fit_loss_after_update",
        {
            "q2_fit_gait": [
                (
                    "        losses.append(loss.item())",
                    "        losses.append(torch.mean((net(inputs) - targets) ** 2).item())",
                )
            ]
        },
        case=("losses[0]",),
        why="records the loss after the update (off by one epoch)",
    ),
    Mistake(
        "fit_sum_not_mean",
        {"q2_fit_gait": [(LOSS, LOSS.replace("torch.mean(", "torch.sum("))]},
        case=("losses[0]",),
        why="sum of squared errors instead of their mean",
    ),
    Mistake(
        "fit_scheduler_before_optimizer",
        {"q2_fit_gait": [("        optimizer.step()\n" + SCHED, SCHED + "        optimizer.step()\n")]},
        case=("cosine", "epoch"),
        why="steps the schedule before the optimizer: every epoch one lr early",
    ),
    Mistake(
        "fit_no_eta_min",
        {"q2_fit_gait": [("eta_min=final_lr)\n", ")\n")]},
        case=("cosine", "epoch"),
        why="forgets eta_min: the cosine ends at 0, not at final_lr",
    ),
    Mistake(
        "fit_left_unimplemented",
        {
            "q2_fit_gait": [
                (
                    "    optimizer = torch.optim.Adam(net.parameters(), lr=lr)\n",
                    '    raise NotImplementedError("q2_fit_gait: later")\n',
                )
            ]
        },
        case=("not implemented",),
        public=False,
        why="q2 left for later, q4 written: lesson_net never exists (q4 is judged on the stand-in, with a note)",
    ),
    # q3: the phase encoding
    Mistake("phase_cos_first", COS_SIN, case=("period", "column"), why="cos columns before sin columns"),
    Mistake(
        "phase_no_two_pi", NO_2PI, case=("period",), why="forgets 2π: not periodic (the own gait kicks at the wrap)"
    ),
    Mistake(
        "phase_k_from_zero",
        {
            "q3_phase_features": [
                ("torch.arange(1, harmonics + 1, dtype=t.dtype)", "torch.arange(harmonics, dtype=t.dtype)")
            ]
        },
        case=("period",),
        why="harmonics k = 0..K-1 (a constant column, the top harmonic missing)",
    ),
    Mistake(
        "phase_ignores_period",
        {"q3_phase_features": [(ANGLE, ANGLE.replace(" / period", ""))]},
        case=("period",),
        why="2πkt without dividing by the period (harmless in the lesson, where T = 1 s)",
    ),
    # q4: the gait
    Mistake(
        "gait_no_denormalise",
        NO_DENORM,
        case=("grader network", "joint"),
        why="returns the network's normalised outputs",
    ),
    Mistake(
        "gait_divides_by_std",
        {"q4_walking_gait": [(GAIT, "(lesson_net(x) / q_std + q_mean)")]},
        case=("grader network", "joint"),
        why="undoes the normalisation the wrong way (÷ std)",
    ),
    Mistake(
        "gait_adds_mean_first",
        {"q4_walking_gait": [(GAIT, "((lesson_net(x) + q_mean) * q_std)")]},
        case=("grader network", "joint"),
        why="(y + mean) × std instead of y × std + mean",
    ),
    # q5: the policy's inputs
    Mistake(
        "inputs_attitude_unscaled",
        {"q5_policy_inputs": [("obs[:, 1:] * ATTITUDE_SCALE", "obs[:, 1:]")]},
        case=("column", "roll"),
        why="forgets ATTITUDE_SCALE: tilts of a few hundredths reach the network",
    ),
    Mistake(
        "inputs_phase_raw",
        {"q5_policy_inputs": [("phase_features(obs[:, 0] * T, T, HARMONICS), ", "obs[:, :1], ")]},
        case=("observations", "shape"),
        why="feeds the raw phase instead of its sin/cos features",
    ),
    # q6: behavioural cloning
    Mistake(
        "clone_global_stats",
        {"q6_clone_expert": [(STATS, "    mean, std = y.mean(), y.std().clamp_min(1e-3)")]},
        case=("per-joint",),
        why="one mean and std over all joints instead of per joint",
    ),
    Mistake(
        "clone_targets_unnormalised",
        {
            "q6_clone_expert": [
                ("(y - mean) / std, epochs, lr=1e-2, final_lr=1e-5)\n", "y, epochs, lr=1e-2, final_lr=1e-5)\n")
            ]
        },
        case=("targets",),
        why="fits the raw labels but the policy still de-normalises",
    ),
    Mistake(
        "clone_not_seeded",
        {"q6_clone_expert": [(SEED, "")]},
        case=("initial weights",),
        why="never seeds torch: the clone depends on whatever ran before",
    ),
    Mistake(
        "clone_seeded_after_the_network",
        {
            "q6_clone_expert": [
                (
                    SEED + "    net = make_gait_net(2 * HARMONICS + 4)\n",
                    "    net = make_gait_net(2 * HARMONICS + 4)\n" + SEED,
                )
            ]
        },
        case=("initial weights",),
        why="seeds torch after building the network: the seed sets nothing",
    ),
    Mistake(
        "clone_std_not_floored",
        {"q6_clone_expert": [(STATS, "    mean, std = y.mean(0), y.std(0)")]},
        case=("std",),
        why="no floor on the std: a joint that never moves divides by zero",
    ),
    Mistake(
        "clone_policy_forgets_stats",
        {"q6_clone_expert": [("NetPolicy(net, mean, std, policy_inputs)", "NetPolicy(net, 0.0, 1.0, policy_inputs)")]},
        case=("targets",),
        why="the returned policy does not undo the normalisation",
    ),
    Mistake(
        "clone_seeds_first",
        {"q6_clone_expert": [(SEED, ""), ("    y = torch.as_tensor(", SEED + "    y = torch.as_tensor(")]},
        expect={"q6_clone_expert": 3},
        public=False,
        why="seeds torch before the statistics (nothing random in between): the same clone, full marks",
    ),
    Mistake(
        "clone_lab_lr",
        {"q6_clone_expert": [("epochs, lr=1e-2, final_lr=1e-5)\n", "epochs, lr=1e-3)\n")]},
        case=("final_lr",),
        why="the lab's constant lr 1e-3 instead of the lesson's cosine schedule",
    ),
    # q7: DAgger
    Mistake(
        "dagger_learner_labels_itself",
        {"q7_dagger": [(LABEL, "            data_labels.append(w.action)")]},
        case=("labels", "expert"),
        why="labels the visited states with the learner's own actions",
    ),
    Mistake(
        "dagger_newest_round_only",
        {"q7_dagger": [(ROUND, "        data_obs, data_labels = [], []\n" + ROUND)]},
        case=("refit",),
        why="refits on the newest round's walks only (no aggregation)",
    ),
    Mistake(
        "dagger_drops_round_zero",
        {"q7_dagger": [(START, "    data_obs, data_labels = [], []\n")]},
        case=("refit", "round 0"),
        why="aggregates the learner's rounds but forgets the expert's demonstration",
    ),
    Mistake(
        "dagger_expert_drives",
        {"q7_dagger": [("w = walk(policy, push, stabilized, sim)\n", "w = walk(None, push, stabilized, sim)\n")]},
        case=("expert",),
        why="the expert acts during data collection (that is behavioural cloning again)",
    ),
    Mistake(
        "dagger_same_pushes_every_round",
        {"q7_dagger": [(ROUND, "        for push in rounds[0]:\n")]},
        case=("pushes",),
        why="every round walks the first round's pushes",
    ),
    Mistake(
        "dagger_first_push_only",
        {"q7_dagger": [(ROUND, "        for push in round_pushes[:1]:\n")]},
        case=("calls",),
        why="walks only the first push of each round",
    ),
    Mistake(
        "dagger_round_zero_not_fitted",
        {"q7_dagger": [("    policy = clone_expert(obs, labels, epochs, seed)\n", "    policy = None\n")]},
        case=("first call", "expert"),
        why="no π_0: the expert drives round 1's walks, and policies[0] is None",
    ),
    Mistake(
        "dagger_counts_new_labels_only",
        {"q7_dagger": [("        counts.append(sum(len(o) for o in data_obs))", "        counts.append(len(w.obs))")]},
        case=("labels",),
        why="records the labels of the last walk, not the cumulative |D|",
    ),
    Mistake(
        "dagger_returns_last_policy_only",
        {
            "q7_dagger": [
                ('return {"policies": policies, "labels": counts}', 'return {"policies": [policy], "labels": counts}')
            ]
        },
        case=("policies",),
        why="returns only the final policy in 'policies'",
    ),
    Mistake(
        "dagger_walks_a_round_in_reverse",
        {"q7_dagger": [(ROUND, "        for push in reversed(round_pushes):\n")]},
        expect={"q7_dagger": 4},
        public=False,
        why="walks a round's pushes in another order: the card leaves it free, full marks",
    ),
    Mistake(
        "dagger_prepends_new_data",
        {
            "q7_dagger": [
                ("            data_obs.append(w.obs)\n", "            data_obs.insert(0, w.obs)\n"),
                (LABEL, LABEL.replace("data_labels.append(", "data_labels.insert(0, ")),
            ]
        },
        expect={"q7_dagger": 4},
        public=False,
        why="aggregates each walk in front of the data so far: the same data set, another row order, full marks",
    ),
    Mistake(
        "dagger_refit_after_every_walk",
        {
            "q7_dagger": [
                (REFIT, ""),
                (LABEL, LABEL + "\n" + REFIT.replace("        policy", "            policy").rstrip("\n")),
            ]
        },
        case=("calls",),
        why="refits after every walk",
    ),
    # issue 26: what the cards now fix, each with its case (broken <= half; correct but different: full marks)
    Mistake(
        "fit_final_lr_truthy",
        {"q2_fit_gait": [("if final_lr is not None else None)", "if final_lr else None)")]},
        case=("final_lr = 0.0", "epoch"),
        why="`if final_lr:` treats final_lr = 0.0 as None: no schedule at all",
    ),
    Mistake(
        "net_named_children",
        {
            "q1_gait_net": [
                (
                    "    return torch.nn.Sequential(\n        " + L1 + "\n        " + L2 + "\n        " + OUT,
                    "    from collections import OrderedDict\n    return torch.nn.Sequential(OrderedDict([\n"
                    "        ('first', torch.nn.Linear(n_inputs, 75)), ('act1', torch.nn.LeakyReLU(0.01)),\n"
                    "        ('hidden', torch.nn.Linear(75, 50)), ('act2', torch.nn.LeakyReLU(0.01)),\n"
                    "        ('out', torch.nn.Linear(50, 20))]))",
                )
            ]
        },
        expect={"q1_gait_net": 2},
        public=False,
        why="a Sequential with named children (other state-dict keys): correct, full marks",
    ),
    Mistake(
        "gait_hardcoded_constants",
        {"q4_walking_gait": [("dtype=torch.float32), T, HARMONICS)", "dtype=torch.float32), 1.0, 3)")]},
        case=("HARMONICS = 5",),
        why="hard-codes T = 1.0 and HARMONICS = 3 instead of reading the globals",
    ),
    Mistake(
        "gait_returns_float32",
        {"q4_walking_gait": [(GAIT + ".double().numpy()", GAIT + ".numpy()")]},
        expect={"q4_walking_gait": 3},
        public=False,
        why="returns float32 joint angles: the card accepts both dtypes",
    ),
    Mistake(
        "inputs_hardcoded_harmonics",
        {"q5_policy_inputs": [("phase_features(obs[:, 0] * T, T, HARMONICS)", "phase_features(obs[:, 0] * T, T, 3)")]},
        case=("HARMONICS = 5",),
        why="hard-codes HARMONICS = 3 instead of reading the global",
    ),
    Mistake(
        "inputs_phase_divided_by_t",
        {
            "q5_policy_inputs": [
                ("phase_features(obs[:, 0] * T, T, HARMONICS)", "phase_features(obs[:, 0] / T, T, HARMONICS)")
            ]
        },
        case=("T = 0.8",),
        why="divides the phase by the period instead of scaling it to a time",
    ),
    Mistake(
        "inputs_phase_not_scaled_to_time",
        {
            "q5_policy_inputs": [
                ("phase_features(obs[:, 0] * T, T, HARMONICS)", "phase_features(obs[:, 0], T, HARMONICS)")
            ]
        },
        case=("T = 0.8",),
        why="the issue's case: the phase given as a time (no × T), invisible with the lesson's T = 1 s",
    ),
    # two independent mistakes
    Mistake(
        "relu_and_cos_first",
        {**RELU, **COS_SIN},
        case=(),
        why="the issue's case: q1 and q3 wrong, the own gait still walks; q4 keeps full marks",
    ),
    Mistake(
        "never_stepped_and_no_denormalise",
        {**NO_STEP, **NO_DENORM},
        case=(),
        why="a schedule never stepped and a gait left normalised",
    ),
    Mistake(
        "no_zero_grad_and_no_two_pi",
        {**NO_ZERO, **NO_2PI},
        case=(),
        why="both spoil the own gait: q4 is judged on the stand-in network",
    ),
    Mistake(
        "unscaled_inputs_and_learner_labels",
        {
            "q5_policy_inputs": [("obs[:, 1:] * ATTITUDE_SCALE", "obs[:, 1:]")],
            "q7_dagger": [(LABEL, "            data_labels.append(w.action)")],
        },
        case=(),
        why="q5 and q7 wrong: q6 and q7's other steps keep their points through the trusted q5/q6",
    ),
]
