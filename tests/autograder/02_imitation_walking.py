"""Hidden checks of lesson 02: imitation learning of a humanoid walk.

q1-q3 run on grader-drawn inputs beside the solution (q2's Adam steps spied on). q4: ``walking_gait`` on a swapped-in
grader network must give its de-normalised outputs on the student's phase features; the notebook's own gait is walked
in the grader's MuJoCo simulation, or where it fails, a stand-in trained with the reference q1-q2 (with a note)."""
import functools

import numpy as np

from labkit.grader.authoring import (Recorder, Unusable, all_of, array, check, close, fmt, guard, judge, kernel, optimizer_lrs,
                                     params_of, probe, swapped, value)

# About 20 s of notebook on an idle 2-core laptop. LESSON_EPOCHS 300: 0.05° held-out RMSE (q4's bar: 0.3°). Section 5:
# one clone per kind, one DAgger round, 2 test pushes (the judges walk their own).
GRADING_PARAMETERS = {"LAB_EPOCHS": 1000, "CURVE_LAB_EPOCHS": [300], "LESSON_BUDGETS": [100], "LESSON_EPOCHS": 300,
                      "VIDEO_SECONDS": 1.0, "BC_EPOCHS": 100, "BC_WALKS": [1], "DAGGER_ROUNDS": 1, "TEST_PUSHES": 2}
CELL_TIMEOUT, NOTEBOOK_TIMEOUT, PROBE_TIMEOUT = 120, 400, 60
Q2_EPOCHS = 150
Q2_CASES = {"const": "constant lr = 0.005, 150 epochs",
            "cosine": "cosine from lr = 0.005 to final_lr = 0.0001, 150 epochs"}
TARGET_RMSE_DEG, TARGET_JUMP_DEG, TARGET_DISTANCE = 0.3, 0.2, 0.9   # distance: a fraction of the expert's
SWAPPED = "walking_gait = phase features of t → lesson_net → × q_std + q_mean"
STAND_IN = "a network the grader trained (reference make_gait_net and fit_gait, the card's phase features)"


# --- grader-drawn inputs: the probe (in the kernel) and the judge (here) draw them alike ------------
@kernel
def input_sizes(rng):
    """q1's two networks: one input, and a drawn number of inputs."""
    return 1, int(rng.integers(2, 9))


@kernel
def phase_cases(rng):
    """q3's three cases: (period, harmonics, 33 times from -period to 3·period)."""
    cases = []
    for _ in range(3):
        period, harmonics = float(rng.uniform(0.4, 2.5)), int(rng.integers(1, 7))
        cases.append((period, harmonics, rng.uniform(-period, 3 * period, 33)))
    return cases


@kernel
def phase_grid(rng):
    """q4's held-out phases: 97 sorted times in the expert's 1 s cycle (asserted in expert_and_walk)."""
    import numpy as np
    return np.sort(rng.uniform(0.0, 1.0, 97))


@kernel
def card_phase_features(t, period, harmonics):
    """The card's encoding, for q4's stand-in and where the student's raises (q3 cannot be bound in q4)."""
    import torch
    angle = 2 * torch.pi * t[:, None] * torch.arange(1, harmonics + 1, dtype=t.dtype) / period
    return torch.cat([torch.sin(angle), torch.cos(angle)], dim=1)


@probe("q1_gait_net")
def network_on_drawn_weights(ns, rng):
    import torch
    out = {}
    for i, n_in in enumerate(input_sizes(rng)):
        net = ns["make_gait_net"](n_in)
        params = list(net.parameters())
        with torch.no_grad():
            for p in params:   # grader-drawn weights, in the order the layers were declared
                p.copy_(torch.as_tensor(rng.normal(0, 0.5, tuple(p.shape)), dtype=p.dtype))
            out[f"y{i}"] = net(torch.as_tensor(rng.normal(0, 2, (16, n_in)), dtype=torch.float32)).double()
        out[f"shapes{i}"] = [list(p.shape) for p in params]
    return out


@judge("q1_gait_net")
def network_matches(got, ref, ctx):
    sizes = input_sizes(ctx.rng("q1_gait_net"))
    shapes = [check(value(got, f"shapes{i}") == ref[f"shapes{i}"], "", f"make_gait_net({n}): your parameter "
                    f"shapes {value(got, f'shapes{i}')}, expected {ref[f'shapes{i}']}") for i, n in enumerate(sizes)]
    what = ("outputs of the network (Linear, LeakyReLU(0.01), ..., linear output)", "outputs with several inputs")
    return [all_of(shapes, "layer sizes n_inputs → 75 → 50 → 20", weight=0.5),
            *[close(got, ref, f"y{i}", what[i], rtol=1e-4, atol=1e-5, case=f"make_gait_net({n}) with grader-drawn "
                    "weights", describe=lambda idx: f"input sample {idx[0]}, output {idx[1]}", central=True)
              for i, n in enumerate(sizes)]]


@probe("q2_fit_gait")
def fit_drawn_curves(ns, rng):
    import torch
    x = torch.as_tensor(rng.uniform(0, 1, (40, 1)), dtype=torch.float32)
    y = torch.as_tensor(rng.normal(0, 1, (1, 5)) * torch.sin(6 * x).numpy() + rng.normal(0, 0.1, (1, 5)),
                        dtype=torch.float32)
    out = {}
    for key, schedule in (("const", {}), ("cosine", {"final_lr": 1e-4})):
        torch.manual_seed(int(rng.integers(1 << 30)))
        net = torch.nn.Sequential(torch.nn.Linear(1, 32), torch.nn.Tanh(), torch.nn.Linear(32, 5))
        with optimizer_lrs(torch.optim.Adam, net.parameters()) as lrs:
            losses = ns["fit_gait"](net, x, y, epochs=150, lr=5e-3, **schedule)
        with torch.no_grad():
            out[f"pred_{key}"] = net(x).double()
        out[f"losses_{key}"], out[f"lrs_{key}"] = [float(v) for v in losses], lrs
    return {**out, "y": y}


def training_result(got, ref, key, case, y):
    """The first loss (the untrained network's MSE); the trained network's error, measured here."""
    losses, pred = array(got, f"losses_{key}", shape=(Q2_EPOCHS,)), array(got, f"pred_{key}", shape=y.shape)
    first, ref_pred = float(array(ref, f"losses_{key}")[0]), array(ref, f"pred_{key}")
    mse, ref_mse = float(np.mean((pred - y) ** 2)), float(np.mean((ref_pred - y) ** 2))
    return [check(abs(losses[0] - first) <= 1e-4 * max(1.0, first), "the first loss is the mean squared error of "
                  "the untrained network", f"{case}: your losses[0] = {fmt(losses[0])}, expected {fmt(first)} (the "
                  "MSE over all samples and outputs, before the first update)", central=True),
            check(np.isfinite(mse) and mse <= 1.25 * ref_mse + 1e-6, "the trained network's error on the grader's "
                  f"data", f"{case}: after training, your network's MSE is {fmt(mse)}, the reference's {fmt(ref_mse)}",
                  weight=1.5, central=True)]


@judge("q2_fit_gait")
def training_matches(got, ref, ctx):
    checks, y = [], array(ref, "y")
    for key, case in Q2_CASES.items():
        cosine, lrs = key == "cosine", value(got, f"lrs_{key}")
        steps = len(lrs) if isinstance(lrs, list) else 0
        checks += [check(steps == Q2_EPOCHS, f"one Adam step per epoch ({case})", f"{case}: your fit_gait took "
                         f"{steps} torch.optim.Adam steps on the network, expected {Q2_EPOCHS}", weight=0.5),
                   close(got, ref, f"lrs_{key}", "learning rate of every epoch" + (
                         " (the cosine schedule is stepped once per epoch, after the optimizer)" if cosine else ""),
                         rtol=1e-6, atol=1e-12, case=case, describe=lambda idx: f"epoch {idx[0]}",
                         weight=1.5 if cosine else 0.5, central=cosine),
                   *guard(f"training ({case})", lambda: training_result(got, ref, key, case, y), weight=2.5,
                          central=True)]
    return checks


@probe("q3_phase_features")
def features_of_drawn_times(ns, rng):
    import torch
    return {f"f{i}": ns["phase_features"](torch.as_tensor(t, dtype=torch.float32), period, harmonics).double()
            for i, (period, harmonics, t) in enumerate(phase_cases(rng))}


@judge("q3_phase_features")
def features_match(got, ref, ctx):
    return [close(got, ref, f"f{i}", "sin/cos phase features", rtol=1e-4, atol=2e-5, central=True,
                  case=f"period {period:.4g} s, {h} harmonics", describe=lambda idx, t=t, h=h: f"t = {t[idx[0]]:.4g} "
                  f"s, column {idx[1]} ({'sin' if idx[1] < h else 'cos'} k = {idx[1] % h + 1})")
            for i, (period, h, t) in enumerate(phase_cases(ctx.rng("q3_phase_features")))]


@probe("q4_walking_gait", uses=["q1_gait_net", "q2_fit_gait"])
def gait_swapped_own_and_stand_in(ns, rng):
    import numpy as np
    import torch
    grid = phase_grid(rng)
    times = {"grid": grid, "control": np.arange(100) * 0.01, "ends": np.array([1.0 - 1e-6, 0.0])}
    gait, h = ns["walking_gait"], int(ns["HARMONICS"])
    targets = lambda: {k: np.asarray(gait(t), dtype=np.float64) for k, t in times.items()}  # noqa: E731
    # 1. on a grader network and statistics, with the student's phase features (the card's where they fail: q3)
    t_grid, swap = torch.as_tensor(grid, dtype=torch.float32), {}
    try:
        features = np.asarray(torch.as_tensor(ns["phase_features"](t_grid, ns["T"], h)).detach().double().numpy())
        assert features.shape == (len(grid), 2 * h)
    except Exception:
        swap["phase_features"] = card_phase_features
        features = card_phase_features(t_grid, ns["T"], h).double().numpy()
    net = torch.nn.Sequential(torch.nn.Linear(2 * h, 16), torch.nn.Tanh(), torch.nn.Linear(16, 20))
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.as_tensor(rng.normal(0, 0.5, tuple(p.shape)), dtype=p.dtype))
    mean = torch.as_tensor(rng.normal(0, 0.3, 20), dtype=torch.float32)
    std = torch.as_tensor(rng.uniform(0.05, 0.5, 20), dtype=torch.float32)
    with swapped(ns, {"lesson_net": net, "q_mean": mean, "q_std": std, **swap}):
        out = {"swapped": np.asarray(gait(grid), dtype=np.float64), "features": features,
               "swap_net": params_of(net), "swap_mean": mean, "swap_std": std}
    # 2. the artefact, the notebook's own trained lesson_net: its targets, or what went wrong (a string).
    missing = ", ".join(k for k in ("lesson_net", "q_mean", "q_std") if k not in ns)
    try:
        out["own"] = (f"your notebook has no {missing}: the cell that trains lesson_net (section 3, the lesson's "
                      "scheme) raised before defining it") if missing else targets()
    except Exception as exc:
        out["own"] = f"walking_gait on your notebook's own lesson_net raised {type(exc).__name__}: {str(exc)[:200]}"
    # 3. a stand-in: the lesson's recipe with the reference q1-q2 and the card's phase features.
    t_train, q_train = (torch.as_tensor(np.asarray(v), dtype=torch.float32) for v in (ns["data"].t, ns["data"].q))
    q_mean, q_std = q_train.mean(0), q_train.std(0).clamp_min(1e-3)
    torch.manual_seed(0)
    net = ns["make_gait_net"](2 * h)
    ns["fit_gait"](net, card_phase_features(t_train, ns["T"], h), (q_train - q_mean) / q_std, 300, lr=1e-2,
                   final_lr=1e-5)
    with swapped(ns, {"lesson_net": net, "q_mean": q_mean, "q_std": q_std, "phase_features": card_phase_features}):
        out["trusted"] = targets()
    return out


@functools.lru_cache(maxsize=1)
def expert_and_walk():
    from labkit.humanoid import Simulator, WalkingExpert
    expert = WalkingExpert()
    assert abs(expert.cycle_period - 1.0) < 1e-12 and expert.gait.control_dt == 0.01   # the probe's times
    sim = Simulator(expert.robot)
    return expert, sim, sim.play(expert.trajectory()[1], expert.initial_pelvis())


def swapped_network(got, grid):
    """The grader's network, recomputed here, on the student's phase features of the grid, de-normalised."""
    from labkit.humanoid import JOINT_NAMES
    feats, weights = array(got, "features"), value(got, "swap_net")
    if feats.ndim != 2 or feats.shape[0] != len(grid) or not isinstance(weights, list) or len(weights) != 4:
        raise Unusable("the grader's network or the phase features of its grid did not come back from the kernel")
    w1, b1, w2, b2 = (array(w) for w in weights)
    expected = (np.tanh(feats @ w1.T + b1) @ w2.T + b2) * array(got, "swap_std") + array(got, "swap_mean")
    return close(got, {"swapped": expected}, "swapped", SWAPPED, rtol=1e-4, atol=1e-4, weight=3, central=True,
                 case="a grader network and statistics in place of lesson_net, q_mean, q_std",
                 describe=lambda idx: f"t = {grid[idx[0]]:.4f} s, joint {JOINT_NAMES[idx[1]]}")


def gait_checks(targets, grid, who):
    """The card's bars for a gait's joint targets (RMSE, wrap jump, the looped walk); messages start with ``who``."""
    from labkit.humanoid.data import play_gait
    q_grid, q_control, ends = (array(targets, k, shape=shape) for k, shape in
                               (("grid", (len(grid), 20)), ("control", (100, 20)), ("ends", (2, 20))))
    if not all(np.all(np.isfinite(a)) for a in (q_grid, q_control, ends)):
        raise Unusable("the joint targets contain NaN or inf")
    expert, sim, expert_walk = expert_and_walk()
    truth = np.array([expert.joint_targets(expert.cycle_start + s) for s in grid])
    rmse, jump = np.degrees(np.sqrt(np.mean((q_grid - truth) ** 2))), np.degrees(np.abs(ends[0] - ends[1]).max())
    walk = play_gait(q_control, expert, sim)
    ratio = float(walk.distance / expert_walk.distance)
    return [check(bool(rmse <= TARGET_RMSE_DEG), f"held-out RMSE on a grader-drawn phase grid ≤ {TARGET_RMSE_DEG}°",
                  f"{who}RMSE {rmse:.2f}° on {len(grid)} grader-drawn phases, expected ≤ {TARGET_RMSE_DEG}° (the "
                  "solution: about 0.05°)", central=True),
            check(bool(jump <= TARGET_JUMP_DEG), f"wrap-around jump ≤ {TARGET_JUMP_DEG}°", f"{who}the cycle's end "
                  f"(t = 0.999999 s) and start (t = 0) differ by {jump:.2f}°, expected ≤ {TARGET_JUMP_DEG}°"),
            check(not walk.fell and ratio >= TARGET_DISTANCE,
                  f"the looped gait walks the grader's robot ≥ {TARGET_DISTANCE:.0%} of the expert's distance",
                  f"{who}" + ("the robot fell" if walk.fell else f"it walked {ratio:.0%} of the expert's distance, "
                                f"expected ≥ {TARGET_DISTANCE:.0%}"), central=True)]


@judge("q4_walking_gait")
def gait_measured_and_walked(got, ref, ctx):
    grid, own = phase_grid(ctx.rng("q4_walking_gait")), value(got, "own")   # joint targets, or why none (a string)
    checks = guard(SWAPPED, lambda: swapped_network(got, grid), weight=3, central=True)
    mine = [check(False, "", own)] if isinstance(own, str) else guard("", lambda: gait_checks(own, grid, ""))
    if all(c.passed for c in mine):   # the notebook's own gait passes every bar: it is the one judged
        return checks + mine
    why = own if isinstance(own, str) else "the gait of your notebook's own lesson_net: " + "; ".join(
        c.message for c in mine if not c.passed)
    note = check(False, "your notebook's own trained gait (a note, no points)", f"{why}. Your walking_gait was judged "
                 f"instead on {STAND_IN}: look for the cause in those exercises or in the training cell.", weight=0)
    return checks + guard(f"the learned gait (on {STAND_IN})", lambda: gait_checks(
        value(got, "trusted"), grid, f"your walking_gait on {STAND_IN}: "), weight=3, central=True) + [note]


# --- q5-q7: the closed loop (pushes, behavioural cloning, DAgger) ------------------------------------
@kernel
def loop_case(rng):
    """Grader-drawn: 17 observations (q5), the seeds of the pushes (q6: 1 demo walk; q7: 4 training, 8 test)."""
    import numpy as np
    obs = np.column_stack([rng.uniform(0, 1, 17), rng.normal(0, 0.05, (17, 2)), rng.normal(0, 0.5, (17, 2))])
    return obs, *(int(s) for s in rng.integers(0, 1 << 20, 3))


def card_policy(ev, T=1.0, h=3):
    """The student's exported network and statistics with the card's inputs, in numpy: obs (5,) -> (20,)."""
    w = [array(p) for p in value(ev, "params", [])]
    mean, std = array(ev, "mean", shape=(20,)), array(ev, "std", shape=(20,))
    if [p.shape for p in w] != [(75, 10), (75,), (50, 75), (50,), (20, 50), (20,)]:
        raise Unusable(f"your final policy's parameter shapes are {[p.shape for p in w]}: the lab's 10 → 75 → 50 → 20")
    leaky, k = (lambda z: np.where(z > 0, z, 0.01 * z)), np.arange(1, h + 1)  # noqa: E731
    def act(o):
        x = np.concatenate([np.sin(2 * np.pi * k * o[0]), np.cos(2 * np.pi * k * o[0]), o[1:] * [10, 10, 1, 1]])
        return (leaky(leaky(x @ w[0].T + w[1]) @ w[2].T + w[3]) @ w[4].T + w[5]) * std + mean
    return act


@probe("q5_policy_inputs", uses=["q3_phase_features"])
def inputs_of_drawn_observations(ns, rng):
    import torch
    obs = loop_case(rng)[0]
    out = {"numpy": ns["policy_inputs"](obs), "tensor": ns["policy_inputs"](torch.as_tensor(obs, dtype=torch.float32))}
    return {**{k: v.double() for k, v in out.items()}, "dtypes": [str(v.dtype) for v in out.values()]}


@judge("q5_policy_inputs")
def inputs_match(got, ref, ctx):
    obs = loop_case(ctx.rng("q5_policy_inputs"))[0]
    name = lambda j: f"sin k = {j + 1}" if j < 3 else f"cos k = {j - 2}" if j < 6 else ["10·roll", "10·pitch", "roll rate", "pitch rate"][j - 6]  # noqa: E731
    return [*[close(got, ref, k, "the policy's inputs [sin, cos of the phase; 10·roll, 10·pitch, roll rate, pitch rate]",
                    rtol=1e-4, atol=2e-5, central=True, case=f"17 grader-drawn observations as a {k}", weight=2,
                    describe=lambda i: f"observation {i[0]} (phase {obs[i[0], 0]:.3f}), column {i[1]} ({name(i[1])})")
              for k in ("numpy", "tensor")],
            check(value(got, "dtypes") == ["torch.float32"] * 2, "a float32 tensor", f"your policy_inputs returned "
                  f"{value(got, 'dtypes')}, expected torch.float32 for numpy and tensor inputs", weight=0.5)]


@probe("q6_clone_expert", uses=["q1_gait_net", "q2_fit_gait", "q3_phase_features", "q5_policy_inputs"])
def clone_of_a_pushed_walk(ns, rng):
    from labkit.humanoid.pushes import push_set, walk
    demo, test = (walk(None, p) for p in push_set(loop_case(rng)[1], n=2))
    fit = lambda a: {"x": a["inputs"], "y": a["targets"], "args": [a["epochs"], a["lr"], a["final_lr"]]}  # noqa: E731
    with Recorder(ns, {"fit_gait": fit, "make_gait_net": lambda a: a["n_inputs"]}) as rec:
        policy = ns["clone_expert"](demo.obs, demo.action, 40, seed=int(rng.integers(1000)))
    return {"fits": rec.calls["fit_gait"], "nets": rec.calls["make_gait_net"], "mean": policy.mean, "std": policy.std,
            "targets": policy(test.obs[::10])}


@judge("q6_clone_expert")
def clone_matches(got, ref, ctx):
    fits, case = value(got, "fits", []), "the expert's walk under a grader-drawn push, 40 epochs"
    one = lambda k: close({k: fits[0][k]}, {k: ref["fits"][0][k]}, k, {"x": "fit_gait's inputs: policy_inputs(obs)",  # noqa: E731
                          "y": "fit_gait's targets: (labels - mean) / std"}[k], rtol=1e-4, atol=1e-5, case=case, central=True)
    return [check(len(fits) == 1 and value(got, "nets") == [10], "one make_gait_net(10), one fit_gait", f"{case}: your "
                  f"clone_expert built networks of {value(got, 'nets')} inputs and called fit_gait {len(fits)} times, expected "
                  "make_gait_net(2 * HARMONICS + 4 = 10) and one fit_gait", weight=0.5),
            close(got, ref, "mean", "the labels' per-joint mean", rtol=1e-5, atol=1e-6, case=case),
            close(got, ref, "std", "the labels' per-joint std (clamp_min(1e-3))", rtol=1e-4, atol=1e-6, case=case),
            *guard("fit_gait's data", lambda: [one("x"), one("y")], weight=2, central=True),
            check(len(fits) == 1 and list(fits[0]["args"]) == [40, 1e-2, 1e-5], "epochs, lr = 1e-2, final_lr = 1e-5",
                  f"{case}: fit_gait's (epochs, lr, final_lr) = {fits[0]['args'] if fits else None}, expected [40, 0.01, 1e-05]"),
            close(got, ref, "targets", "the returned policy's joint targets on other states", rtol=1e-3, atol=1e-4,
                  case=case + ", states of another walk", weight=2, central=True)]


@probe("q7_dagger", uses=["q1_gait_net", "q2_fit_gait", "q3_phase_features", "q5_policy_inputs", "q6_clone_expert"])
def dagger_spied(ns, rng):
    from labkit.humanoid.pushes import push_set
    pushes, log = push_set(loop_case(rng)[2], n=4), []
    walked = lambda a, w: log.append(["walk", id(a["policy"]) if a["policy"] is not None else None,  # noqa: E731
                                      next((i for i, p in enumerate(pushes) if p == a["push"]), -1), w.steps, w.obs])
    cloned = lambda a, p: log.append(["fit", id(p), len(a["obs"]), a["obs"], a["labels"]])  # noqa: E731
    with Recorder(ns, {"walk": (None, walked), "clone_expert": (None, cloned), "demonstrations": (None, lambda a, r: log.append(
            ["demo", a["n_walks"], a["pushes"] is None, *r])), "expert_labels": (None, lambda a, r: log.append(["label", a["obs"]]))}):
        out = ns["dagger"](2, 2, 30, pushes, seed=int(rng.integers(1000)))
    policy = out["policy"]
    return {"log": log, "labels": out["labels"], "params": params_of(policy.net), "mean": policy.mean, "std": policy.std}


@judge("q7_dagger")
def dagger_checks(got, ref, ctx):
    from labkit.humanoid.pushes import expert_labels, push_set, survival
    log, case = value(got, "log", []), "DAgger, 2 rounds of 2 learner walks under grader-drawn pushes, 30 epochs"
    kinds, want = [e[0] for e in log if e[0] != "label"], ["demo", "fit", "walk", "walk", "fit", "walk", "walk", "fit"]
    demo = log[0] if log and log[0][0] == "demo" else [None] * 6
    order = check(kinds == want and demo[1:3] == [1, True], "round 0: demonstrations(1, None, ...) and a fit; each round: "
                  "its walks, then one refit", f"{case}: your calls were {kinds}" + (f", demonstrations({demo[1]}, "
                  f"{'None' if demo[2] else 'pushes'})" if demo[0] else "") + f", expected {want}, demonstrations(1, None)",
                  central=True)
    if not order.passed:
        return [order]
    walks, fits = [e for e in log if e[0] == "walk"], [e for e in log if e[0] == "fit"]
    latest = [fits[0][1], fits[0][1], fits[1][1], fits[1][1]]
    who = ["the expert (policy None)" if e[1] is None else "the latest clone" if e[1] == k else "an older policy"
           for e, k in zip(walks, latest)]
    drivers = check([e[1] for e in walks] == latest, "the learner drives: each walk gets the latest clone",
                    f"{case}: the 4 walks were driven by {who}", central=True)
    pushed = check([e[2] for e in walks] == [0, 1, 2, 3], "round r walks pushes[(r-1)·W : r·W], in order",
                   f"{case}: your walks used pushes {[e[2] for e in walks]} of the 4 given, expected [0, 1, 2, 3]", central=True)
    o0, a0 = array(demo[4]), array(demo[5])
    rounds = [np.concatenate([o0] + [array(w[4]) for w in walks[:n]]) for n in (0, 2, 4)]
    labels = [np.concatenate([a0] + [expert_labels(array(w[3]), array(w[4])) for w in walks[:n]]) for n in (0, 2, 4)]
    data = [check(f[2] == len(o) and np.allclose(array(f[3]), o, atol=1e-9), "", f"{case}: refit {i} got {f[2]} states, "
                  f"expected the {len(o)} of round 0" + ("" if i == 0 else " and round 1" if i == 1 else f" and rounds 1-{i}")) for i, (f, o) in enumerate(zip(fits, rounds))]
    lab = [check(array(f[4]).shape == y.shape and np.allclose(array(f[4]), y, atol=1e-6), "", f"{case}: refit {i}'s labels "
                 "are not the stabilised expert's in the visited states (expert_labels(w.steps, w.obs)): the expert labels, "
                 "the learner only acts") for i, (f, y) in enumerate(zip(fits, labels))]
    counts = check(value(got, "labels") == [len(o) for o in rounds], "labels: cumulative counts after each round",
                   f"{case}: your labels {value(got, 'labels')}, expected {[len(o) for o in rounds]}", weight=0.5)
    pushes = push_set(loop_case(ctx.rng("q7_dagger"))[3], n=8)

    def outcome():
        mine, best = survival(card_policy(got), pushes), survival(card_policy(ref), pushes)
        return check(mine >= best - 0.13, "the final policy survives the grader's pushes as often as the reference's",
                     f"{case}: your final policy survives {mine:.0%} of 8 grader-drawn pushes in the grader's simulator, "
                     f"the reference's {best:.0%}", central=True)
    return [order, drivers, pushed, all_of(data, "every refit gets all the states so far", central=True, weight=2),
            all_of(lab, "the stabilised expert labels every visited state", central=True, weight=2), counts,
            *guard("the final policy under pushes", outcome, weight=2, central=True)]
