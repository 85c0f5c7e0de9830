"""Hidden checks of lesson 02 (a humanoid walk by imitation): grader-drawn cases, spies on the loops, learned gaits
walked in MuJoCo."""

import functools

import numpy as np

from labkit.grader.authoring import (
    Recorder,
    Unusable,
    all_of,
    array,
    by_content,
    check,
    close,
    fmt,
    guard,
    judge,
    kernel,
    list_or,
    optimizer_lrs,
    params_of,
    probe,
    same_tensors,
    sequential_with,
    swapped,
    tagged,
    value,
    within,
)
from labkit.humanoid import JOINT_NAMES, data, pushes  # the provided code: a gait's yardsticks, walks under pushes

GRADING_PARAMETERS = {
    "LAB_EPOCHS": 1000,
    "CURVE_LAB_EPOCHS": [300],
    "LESSON_BUDGETS": [100],
    "LESSON_EPOCHS": 300,
    "VIDEO_SECONDS": 1.0,
    "BC_EPOCHS": 100,
    "BC_WALKS": [1],
    "DAGGER_ROUNDS": 1,
    "EXPERIMENT_SEEDS": [0],
    "TEST_PUSHES": 2,
}
CELL_TIMEOUT = 120
NOTEBOOK_TIMEOUT = 400  # the notebook: ~20 s (LESSON_EPOCHS 300: RMSE 0.05°, q4's bar 0.3°)
PROBE_TIMEOUT = 60
STEPPED = " (the cosine schedule is stepped once per epoch, after the optimizer)"
Q2_CASES = {  # case, the lr check's note, weight, central, the card's rule
    "const": ("constant lr = 0.005, 150 epochs", "", 0.5, False, "constant"),
    "cosine": ("cosine from lr = 0.005 to final_lr = 0.0001, 150 epochs", STEPPED, 1.5, True, "cosine"),
    "zero": (
        "cosine from lr = 0.005 to final_lr = 0.0, 150 epochs",
        STEPPED + "; final_lr = 0.0 is a schedule too",
        1,
        True,
        "zero_final",
    ),
}
# q4's bars (distance: a fraction of the expert's), what they check, central:
RMSE_DEG = 0.3
JUMP_DEG = 0.2
DISTANCE = 0.9
Q4_BARS = [
    (f"held-out RMSE on a grader-drawn phase grid ≤ {RMSE_DEG}°", True, "accurate"),
    (f"wrap-around jump ≤ {JUMP_DEG}°", False, "periodic"),
    (f"the looped gait walks the grader's robot ≥ {DISTANCE:.0%} of the expert's distance", True, "walks"),
]
Q4_SWAPS = [  # suffix, weight, case
    ("", 2, "a grader network and statistics in place of lesson_net, q_mean, q_std"),
    ("2", 1, "a grader network and statistics in place of lesson_net, q_mean, q_std, and T = 1.25 s, HARMONICS = 5"),
]
SWAPPED = "walking_gait = phase features of t → lesson_net → × q_std + q_mean"
STAND_IN = "a network the grader trained (reference make_gait_net and fit_gait, the card's phase features)"
Q7_CALLS = ["fit", "walk", "walk", "fit", "walk", "walk", "fit"]  # dagger's spied calls, expert_labels aside


@kernel
def loop_case(rng):  # 17 observations (q5), the seeds of the pushes (q6: 1 demo walk; q7: 4 training, 8 test)
    import numpy as np

    obs = np.column_stack([rng.uniform(0, 1, 17), rng.normal(0, 0.05, (17, 2)), rng.normal(0, 0.5, (17, 2))])
    return obs, *(int(s) for s in rng.integers(0, 1 << 20, 3))


@kernel
def card_phase_features(t, period, harmonics):  # the card's encoding: q4's stand-in, and where the student's raises
    import torch

    angles = 2 * torch.pi * t[:, None] * torch.arange(1, harmonics + 1, dtype=t.dtype) / period
    return torch.cat([f(angles) for f in (torch.sin, torch.cos)], 1)


@probe("q1_gait_net")
def network_on_drawn_weights(ns, rng):
    import torch

    out = {}
    for i, n_in in enumerate((1, int(rng.integers(2, 9)))):  # one input, and a drawn number of inputs
        with torch.no_grad():  # grader-drawn weights, in the order the layers were declared
            net = ns["make_gait_net"](n_in)
            params = list(net.parameters())
            for p in params:
                p.copy_(torch.as_tensor(rng.normal(0, 0.5, tuple(p.shape)), dtype=p.dtype))
            out[f"y{i}"] = net(torch.as_tensor(rng.normal(0, 2, (16, n_in)), dtype=torch.float32)).double()
        out[f"shapes{i}"] = [list(p.shape) for p in params]
    return out


def sample_and_output(idx):
    return f"input sample {idx[0]}, output {idx[1]}"


@judge("q1_gait_net")
def network_matches(got, ref, ctx):
    sizes = [(i, ref[f"shapes{i}"][0][1]) for i in (0, 1)]  # the drawn number of inputs: the first layer's width
    shapes = [
        check(
            value(got, f"shapes{i}") == ref[f"shapes{i}"],
            "",
            f"make_gait_net({n}): your parameter shapes {value(got, f'shapes{i}')}, expected {ref[f'shapes{i}']}",
        )
        for i, n in sizes
    ]
    layers = tagged("shape", all_of(shapes, "layer sizes n_inputs → 75 → 50 → 20", weight=0.5))
    whats = ("outputs of the network (Linear, LeakyReLU(0.01), ..., linear output)", "outputs with several inputs")
    outputs = [
        close(
            got,
            ref,
            f"y{i}",
            what,
            rtol=1e-4,
            atol=1e-5,
            central=True,
            case=f"make_gait_net({n}) with grader-drawn weights",
            describe=sample_and_output,
            rule="values",
        )
        for (i, n), what in zip(sizes, whats)
    ]
    return [*layers, *outputs]


@probe("q2_fit_gait")
def fit_drawn_curves(ns, rng):
    import torch

    x = torch.as_tensor(rng.uniform(0, 1, (40, 1)), dtype=torch.float32)
    curves = rng.normal(0, 1, (1, 5)) * torch.sin(6 * x).numpy() + rng.normal(0, 0.1, (1, 5))  # 5 noisy sines
    y = torch.as_tensor(curves, dtype=x.dtype)
    out = {"y": y}
    for key, schedule in (("const", {}), ("cosine", {"final_lr": 1e-4}), ("zero", {"final_lr": 0.0})):
        torch.manual_seed(int(rng.integers(1 << 30)))
        net = torch.nn.Sequential(torch.nn.Linear(1, 32), torch.nn.Tanh(), torch.nn.Linear(32, 5))
        with optimizer_lrs(torch.optim.Adam, net.parameters()) as lrs:
            losses = ns["fit_gait"](net, x, y, epochs=150, lr=5e-3, **schedule)
        out[f"pred_{key}"] = net(x).detach().double()
        out[f"losses_{key}"] = [float(v) for v in losses]
        out[f"lrs_{key}"] = lrs
    return out


def fit_result(got, ref, key, case):
    """q2: the first loss (the untrained network's MSE); the trained network's error, measured here."""
    losses = array(got, f"losses_{key}", shape=(150,))
    pred = array(got, f"pred_{key}", shape=(40, 5))
    y = array(ref, "y")
    first = float(array(ref, f"losses_{key}")[0])
    mse = float(np.mean((pred - y) ** 2))
    ref_mse = float(np.mean((array(ref, f"pred_{key}") - y) ** 2))
    return [
        check(
            abs(losses[0] - first) <= 1e-4 * max(1.0, first),
            "the first loss is the mean squared error of the untrained network",
            f"{case}: your losses[0] = {fmt(losses[0])}, expected {fmt(first)} (the MSE over all samples and outputs, "
            "before the first update)",
            central=True,
            rule="first_loss",
            margin=1 - abs(losses[0] - first) / (1e-4 * max(1.0, first)),
        ),
        check(
            np.isfinite(mse) and mse <= 1.25 * ref_mse + 1e-6,
            "the trained network's error on the grader's data",
            f"{case}: after training, your network's MSE is {fmt(mse)}, the reference's {fmt(ref_mse)}",
            weight=1.5,
            central=True,
            rule="trains",
            margin=(1.25 * ref_mse + 1e-6 - mse) / (0.25 * ref_mse + 1e-6) if np.isfinite(mse) else -1.0,
        ),
    ]


def epoch(idx):
    return f"epoch {idx[0]}"


@judge("q2_fit_gait")
def training_matches(got, ref, ctx):
    checks = []
    for key, (case, note, weight, central, rule) in Q2_CASES.items():
        steps = len(list_or(got, f"lrs_{key}"))
        checks += [
            check(
                steps == 150,
                f"one Adam step per epoch ({case})",
                f"{case}: your fit_gait took {steps} torch.optim.Adam steps on the network, expected 150",
                weight=0.5,
                rule="one_step",
            ),
            close(
                got,
                ref,
                f"lrs_{key}",
                "learning rate of every epoch" + note,
                rtol=1e-6,
                atol=1e-12,
                case=case,
                describe=epoch,
                weight=weight,
                central=central,
                rule=rule,
            ),
            *guard(
                f"training ({case})",
                functools.partial(fit_result, got, ref, key, case),
                weight=2.5,
                central=True,
                rule="trains",
            ),
        ]
    return checks


@probe("q3_phase_features")
def features_of_drawn_times(ns, rng):
    import torch

    cases = []  # three cases: (period, harmonics, 33 times from -period to 3·period)
    for _ in range(3):
        period = float(rng.uniform(0.4, 2.5))
        harmonics = int(rng.integers(1, 7))
        cases.append((period, harmonics, rng.uniform(-period, 3 * period, 33)))
    features = {
        f"f{i}": ns["phase_features"](torch.as_tensor(t, dtype=torch.float32), p, h).double()
        for i, (p, h, t) in enumerate(cases)
    }
    return {"cases": cases, **features}


def time_and_column(t, h):
    """``describe`` of q3's features at the times ``t`` with ``h`` harmonics: the row's time, the column's term."""

    def describe(idx):
        return f"t = {t[idx[0]]:.4g} s, column {idx[1]} ({'sin' if idx[1] < h else 'cos'} k = {idx[1] % h + 1})"

    return describe


@judge("q3_phase_features")
def features_match(got, ref, ctx):
    return [
        close(
            got,
            ref,
            f"f{i}",
            "sin/cos phase features",
            rtol=1e-4,
            atol=2e-5,
            central=True,
            case=f"period {period:.4g} s, {h} harmonics",
            describe=time_and_column(t, h),
            rule="columns" if i == 0 else "period",
        )
        for i, (period, h, t) in enumerate(ref["cases"])
    ]


@probe("q4_walking_gait", uses=["q1_gait_net", "q2_fit_gait"])
def gait_swapped_own_and_stand_in(ns, rng):  # 1. a grader network; 2. the notebook's own lesson_net; 3. a stand-in
    import numpy as np
    import torch

    from labkit.humanoid.data import lesson_scheme

    grid = np.sort(rng.uniform(0.0, 1.0, 97))  # 97 phases
    gait = ns["walking_gait"]
    h = int(ns["HARMONICS"])
    T = ns["T"]
    times = {"grid": grid, "control": np.arange(100) * 0.01, "ends": np.array([1.0 - 1e-6, 0.0])}

    def targets():
        return {k: np.asarray(gait(t), dtype=np.float64) for k, t in times.items()}

    def on_grid():
        return np.asarray(gait(grid), dtype=np.float64)

    def tried(fn, who):  # fn()'s value, or what went wrong (a string)
        try:
            return fn()
        except Exception as exc:
            return f"{who} raised {type(exc).__name__}: {str(exc)[:200]}"

    def drawn(shape):
        return rng.normal(0, 0.5, shape)

    out = {"grid": grid}
    t_grid = torch.as_tensor(grid, dtype=torch.float32)
    # the notebook's T, HARMONICS; the grader's
    for sfx, T_, h_, swap in (("", T, h, {}), ("2", 1.25, 5, {"T": 1.25, "HARMONICS": 5})):
        try:  # the student's phase features (the card's where they fail: q3's bug)
            features = np.asarray(torch.as_tensor(ns["phase_features"](t_grid, T_, h_)).detach().double().numpy())
            assert features.shape == (len(grid), 2 * h_)
        except Exception:
            swap = {**swap, "phase_features": card_phase_features}
            features = card_phase_features(t_grid, T_, h_).double().numpy()
        net = sequential_with(torch.nn.Linear(2 * h_, 16), torch.nn.Tanh(), torch.nn.Linear(16, 20), params=drawn)
        mean = torch.as_tensor(rng.normal(0, 0.3, 20), dtype=torch.float32)
        std = torch.as_tensor(rng.uniform(0.05, 0.5, 20), dtype=torch.float32)
        with swapped(ns, {"lesson_net": net, "q_mean": mean, "q_std": std, **swap}):
            gait_of_grid = tried(on_grid, "walking_gait")
            out.update(
                {
                    "swapped" + sfx: gait_of_grid,
                    "features" + sfx: features,
                    "swap_net" + sfx: params_of(net),
                    "swap_mean" + sfx: mean,
                    "swap_std" + sfx: std,
                }
            )
    missing = ", ".join(k for k in ("lesson_net", "q_mean", "q_std") if k not in ns)
    if missing:  # the joint targets of the notebook's own lesson_net, or why there are none
        out["own"] = (
            f"your notebook has no {missing}: the cell that trains lesson_net (section 3, the lesson's scheme) raised "
            "before defining it"
        )
    else:
        out["own"] = tried(targets, "walking_gait on your notebook's own lesson_net")

    def card_features(t):
        return card_phase_features(t, T, h)

    net, q_mean, q_std = lesson_scheme(ns["make_gait_net"], ns["fit_gait"], card_features, ns["data"], 2 * h)
    with swapped(ns, {"lesson_net": net, "q_mean": q_mean, "q_std": q_std, "phase_features": card_phase_features}):
        out["trusted"] = targets()  # the stand-in: the lesson's scheme with the reference q1-q2 and the card's features
    return out


def swapped_network(got, grid, sfx, weight, case):
    """q4: walking_gait on the grader's network, recomputed here on the student's features of the grid."""
    mine = value(got, "swapped" + sfx)
    if isinstance(mine, str):
        raise Unusable(f"{case}: {mine}")
    feats = array(got, "features" + sfx)
    weights = value(got, "swap_net" + sfx)
    if feats.ndim != 2 or feats.shape[0] != len(grid) or not isinstance(weights, list) or len(weights) != 4:
        raise Unusable("the grader's network or the phase features of its grid did not come back from the kernel")
    w1, b1, w2, b2 = (array(w) for w in weights)
    expected = (np.tanh(feats @ w1.T + b1) @ w2.T + b2) * array(got, "swap_std" + sfx) + array(got, "swap_mean" + sfx)

    def time_and_joint(idx):
        return f"t = {grid[idx[0]]:.4f} s, joint {JOINT_NAMES[idx[1]]}"

    return close(
        got,
        {"swapped" + sfx: expected},
        "swapped" + sfx,
        SWAPPED,
        rtol=1e-4,
        atol=1e-4,
        weight=weight,
        central=True,
        case=case,
        describe=time_and_joint,
    )


def gait_checks(targets, grid, who):
    """q4: the card's bars for a gait's joint targets; messages start with ``who``."""
    shapes = (("grid", (len(grid), 20)), ("control", (100, 20)), ("ends", (2, 20)))
    q = [array(targets, k, shape=s) for k, s in shapes]
    if not all(np.all(np.isfinite(a)) for a in q):
        raise Unusable("the joint targets contain NaN or inf")
    rmse, jump, walk, ratio = data.gait_measures(grid, *q, period=1.0, control_dt=0.01)  # the probe's times
    passed = (rmse <= RMSE_DEG, jump <= JUMP_DEG, not walk.fell and ratio >= DISTANCE)
    room = (1 - rmse / RMSE_DEG, 1 - jump / JUMP_DEG, -1.0 if walk.fell else (ratio - DISTANCE) / (1 - DISTANCE))
    why = [
        f"RMSE {rmse:.2f}° on {len(grid)} grader-drawn phases, expected ≤ {RMSE_DEG}° (the solution: about 0.05°)",
        f"the cycle's end (t = 0.999999 s) and start (t = 0) differ by {jump:.2f}°, expected ≤ {JUMP_DEG}°",
        "the robot fell" if walk.fell else f"it walked {ratio:.0%} of the expert's distance, expected ≥ {DISTANCE:.0%}",
    ]
    return [
        check(ok, what, who + because, central=central, rule=rule, margin=m)
        for ok, because, m, (what, central, rule) in zip(passed, why, room, Q4_BARS)
    ]


@judge("q4_walking_gait")
def gait_measured_and_walked(got, ref, ctx):
    grid = ref["grid"]  # the grader's phases
    own = value(got, "own")  # the joint targets, or why none (a string)
    checks = []
    for sfx, weight, case in Q4_SWAPS:
        checks += guard(
            SWAPPED, functools.partial(swapped_network, got, grid, sfx, weight, case), weight, True, rule="swapped"
        )
    if isinstance(own, str):
        mine = [check(False, "", own)]
    else:
        mine = guard("", functools.partial(gait_checks, own, grid, ""))
    if all(c.passed for c in mine):  # the notebook's own gait passes every bar: it is the one judged
        return checks + mine
    if isinstance(own, str):
        why = own
    else:
        why = "the gait of your notebook's own lesson_net: " + "; ".join(c.message for c in mine if not c.passed)

    def stand_in():
        return gait_checks(value(got, "trusted"), grid, f"your walking_gait on {STAND_IN}: ")

    note = check(
        False,
        "your notebook's own trained gait (a note, no points)",
        f"{why}. Your walking_gait was judged instead on {STAND_IN}: look for the cause in those exercises or in the "
        "training cell.",
        weight=0,
    )
    return (
        checks + guard(f"the learned gait (on {STAND_IN})", stand_in, weight=3, central=True, rule="accurate") + [note]
    )


@probe("q5_policy_inputs", uses=["q3_phase_features"])
def inputs_of_drawn_observations(ns, rng):
    import torch

    obs = loop_case(rng)[0]
    out = {"numpy": ns["policy_inputs"](obs)}
    with swapped(ns, {"T": 0.8}):  # T ≠ 1 always: a phase that is not scaled to a time shows
        out["period"] = ns["policy_inputs"](obs)
    with swapped(ns, {"HARMONICS": 5, "T": 1.25}):  # the tensor case: globals of the notebook, read at call time
        out["tensor"] = ns["policy_inputs"](torch.as_tensor(obs, dtype=torch.float32))
    return {**{k: v.double() for k, v in out.items()}, "dtypes": [str(v.dtype) for v in out.values()], "obs": obs}


def policy_columns(h):
    """The names of policy_inputs' columns with ``h`` harmonics."""
    phase = [f"{f} k = {k}" for f in ("sin", "cos") for k in range(1, h + 1)]
    return phase + ["10·roll", "10·pitch", "roll rate", "pitch rate"]


def observation_and_column(obs, h):
    """``describe`` of q5's inputs: the observation (with its phase) and the column's name."""

    def describe(i):
        return f"observation {i[0]} (phase {obs[i[0], 0]:.3f}), column {i[1]} ({policy_columns(h)[i[1]]})"

    return describe


@judge("q5_policy_inputs")
def inputs_match(got, ref, ctx):
    obs = ref["obs"]
    kinds = (
        ("numpy", "numpy array", 3, "columns"),
        ("period", "numpy array, with T = 0.8 s", 3, "period"),
        ("tensor", "tensor, with T = 1.25 s, HARMONICS = 5 (2·5 + 4 columns)", 5, "period"),
    )
    inputs = [
        close(
            got,
            ref,
            k,
            "the policy's inputs [sin, cos of the phase; 10·roll, 10·pitch, roll rate, pitch rate]",
            rtol=1e-4,
            atol=2e-5,
            central=True,
            case=f"17 grader-drawn observations as a {kind}",
            weight=2,
            describe=observation_and_column(obs, h),
            rule=rule,
        )
        for k, kind, h, rule in kinds
    ]
    dtypes = check(
        value(got, "dtypes") == ["torch.float32"] * 3,
        "a float32 tensor",
        f"your policy_inputs returned {value(got, 'dtypes')}, expected torch.float32 for numpy and tensor inputs",
        weight=0.5,
        rule="dtype",
    )
    return [*inputs, dtypes]


@probe("q6_clone_expert", uses=["q1_gait_net", "q2_fit_gait", "q3_phase_features", "q5_policy_inputs"])
def clone_of_a_pushed_walk(ns, rng):
    from labkit.humanoid.pushes import push_set, walk

    demo, test = (walk(None, p) for p in push_set(loop_case(rng)[1], n=2))

    def fit_call(a):
        init = params_of(a["net"]) if hasattr(a.get("net"), "parameters") else []
        return {"x": a["inputs"], "y": a["targets"], "args": [a["epochs"], a["lr"], a["final_lr"]], "init": init}

    def n_inputs(a):
        return a["n_inputs"]

    with Recorder(ns, {"fit_gait": fit_call, "make_gait_net": n_inputs}) as rec:
        policy = ns["clone_expert"](demo.obs, demo.action, 40, seed=int(rng.integers(1000)))
    return {
        "fits": rec.calls["fit_gait"],
        "nets": rec.calls["make_gait_net"],
        "mean": policy.mean,
        "std": policy.std,
        "targets": policy(test.obs[::10]),
    }


@judge("q6_clone_expert")
def clone_matches(got, ref, ctx):
    fits = value(got, "fits", [])
    case = "the expert's walk under a grader-drawn push, 40 epochs"

    def fit(k, what):  # fit_gait's argument k against the reference's
        mine = {k: value((fits or [{}])[0], k)}
        return close(mine, {k: ref["fits"][0][k]}, k, what, rtol=1e-4, atol=1e-5, case=case, central=True, rule="data")

    def init():  # the network's initial weights: torch seeded with `seed` right before it is built
        mine = {"init": value((fits or [{}])[0], "init", [])}
        return same_tensors(
            mine,
            {"init": ref["fits"][0]["init"]},
            "init",
            "the network's initial weights (torch.manual_seed(seed) right before make_gait_net)",
            case=case,
            rtol=1e-6,
            atol=1e-7,
            central=True,
        )

    def fit_data():
        return [
            fit("x", "fit_gait's inputs: policy_inputs(obs)"),
            fit("y", "fit_gait's targets: (labels - mean) / std"),
        ]

    return [
        check(
            len(fits) == 1 and value(got, "nets") == [10],
            "one make_gait_net(10), one fit_gait",
            f"{case}: your clone_expert built networks of {value(got, 'nets')} inputs and called fit_gait {len(fits)} "
            "times, expected make_gait_net(2 * HARMONICS + 4 = 10) and one fit_gait",
            weight=0.5,
            rule="network",
        ),
        close(got, ref, "mean", "the labels' per-joint mean", rtol=1e-5, atol=1e-6, case=case, rule="stats"),
        close(
            got,
            ref,
            "std",
            "the labels' per-joint std (clamp_min(1e-3))",
            rtol=1e-4,
            atol=1e-6,
            case=case,
            rule="stats",
        ),
        *guard("the network's initial weights", init, weight=1, central=True, rule="seed"),
        *guard("fit_gait's data", fit_data, weight=2, central=True, rule="data"),
        check(
            len(fits) == 1 and list(fits[0]["args"]) == [40, 1e-2, 1e-5],
            "epochs, lr = 1e-2, final_lr = 1e-5",
            f"{case}: fit_gait's (epochs, lr, final_lr) = {fits[0]['args'] if fits else None}, expected "
            "[40, 0.01, 1e-05]",
            rule="schedule",
        ),
        close(
            got,
            ref,
            "targets",
            "the returned policy's joint targets on other states",
            rtol=1e-3,
            atol=1e-4,
            case=case + ", states of another walk",
            weight=2,
            central=True,
            rule="policy",
        ),
    ]


# q7's survival bar: at most 2 of the 8 pushes fewer than the reference. Measured (docs/performance.md) on 40 run
# seeds x the 2 correct rewrites that change DAgger's walk or data order: their final policies survived -1 (2 cases),
# 0 (70), +1 (7), +2 (1) pushes against the reference's. The old bar of 1 push left a margin of one push.
SURVIVAL_SLACK = 2 / 8 + 0.01


def survives(ev, test, h=3):
    """The share of ``test`` pushes walked by the exported network and statistics, on the card's inputs."""
    w = [array(p) for p in value(ev, "params", [])]
    mean = array(ev, "mean", shape=(20,))
    std = array(ev, "std", shape=(20,))
    if [p.shape for p in w] != [(75, 10), (75,), (50, 75), (50,), (20, 50), (20,)]:
        raise Unusable(f"your final policy's parameter shapes are {[p.shape for p in w]}: the lab's 10 → 75 → 50 → 20")
    return walked_share(w, mean, std, test, h)


@by_content  # the reference's walks are the same for every submission of a run: simulated once per process
def walked_share(w, mean, std, test, h):
    """The share of ``test`` pushes survived by the network of parameters ``w`` and output statistics."""
    k = np.arange(1, h + 1)

    def leaky(z):
        return np.where(z > 0, z, 0.01 * z)

    def inputs(o):
        return np.concatenate([np.sin(2 * np.pi * k * o[0]), np.cos(2 * np.pi * k * o[0]), o[1:] * [10, 10, 1, 1]])

    def policy(o):
        return (leaky(leaky(inputs(o) @ w[0].T + w[1]) @ w[2].T + w[3]) @ w[4].T + w[5]) * std + mean

    return pushes.survival(policy, test)


@probe("q7_dagger", uses=["q1_gait_net", "q2_fit_gait", "q3_phase_features", "q5_policy_inputs", "q6_clone_expert"])
def dagger_spied(ns, rng):
    from labkit.humanoid.pushes import demonstrations, push_set

    case = loop_case(rng)
    train_pushes = push_set(case[2], n=4)
    _, demo_obs, demo_labels = demonstrations(1, None, noise=0.002, seed=case[1])  # round 0: a noisy clean walk
    log = []

    def walked(a, w):
        policy = None if a["policy"] is None else id(a["policy"])
        push = next((i for i, p in enumerate(train_pushes) if p == a["push"]), -1)
        log.append(["walk", policy, push, w.steps, w.obs])

    def cloned(a, p):
        log.append(["fit", id(p), len(a["obs"]), a["obs"], a["labels"]])

    def labelled(a, r):
        log.append(["label", a["obs"]])

    watch = {"walk": (None, walked), "clone_expert": (None, cloned), "expert_labels": (None, labelled)}
    with Recorder(ns, watch):
        out = ns["dagger"](
            demo_obs, demo_labels, [train_pushes[:2], train_pushes[2:]], 30, seed=int(rng.integers(1000))
        )
    policies = list(out["policies"])
    policy = policies[-1]
    return {
        "params": params_of(policy.net),
        "mean": policy.mean,
        "std": policy.std,
        "log": log,
        "labels": out["labels"],
        "policies": [id(p) for p in policies],
        "demo": [demo_obs, demo_labels],
        "test_seed": case[3],
    }


def sorted_rows(*columns):
    """The rows of the side-by-side arrays, sorted (a refit's data judged whatever its row order)."""
    rows = np.hstack([np.asarray(c, float).reshape(len(c), -1) for c in columns])
    return rows[np.lexsort(rows.T[::-1])] if len(rows) else rows


@judge("q7_dagger")
def dagger_checks(got, ref, ctx):
    log = value(got, "log", [])
    case = "DAgger, 2 rounds of 2 learner walks under grader-drawn pushes, 30 epochs"
    demo_obs, demo_labels = (array(a) for a in ref["demo"])

    def say(ok, what, why, rule, **kw):
        return check(ok, what, f"{case}: {why}", **{"central": True, "rule": rule, **kw})

    kinds = [e[0] for e in log if e[0] != "label"]
    first = next((e for e in log if e[0] != "label"), None)
    start = say(
        first is not None
        and first[0] == "fit"
        and first[2] == len(demo_obs)
        and np.allclose(array(first[3]), demo_obs, atol=1e-9),
        "round 0: π_0 = clone_expert of the demonstrations given, before any walk",
        "your first call was "
        + ("none" if first is None else f"{first[0]}" + (f" on {first[2]} states" if first[0] == "fit" else ""))
        + f", expected clone_expert on the {len(demo_obs)} demonstration states",
        "start",
    )
    order = say(
        kinds == Q7_CALLS,
        "each round: its walks, then one refit",
        f"your calls were {kinds}, expected {Q7_CALLS}",
        "refit",
    )
    if not order.passed:
        return [start, order]
    walks = [e for e in log if e[0] == "walk"]
    fits = [e for e in log if e[0] == "fit"]
    latest = [fits[0][1], fits[0][1], fits[1][1], fits[1][1]]
    so_far = [walks[:n] for n in (0, 2, 4)]
    truth = [  # the states so far and the expert's labels there
        (
            np.concatenate([demo_obs] + [array(w[4]) for w in s]),
            np.concatenate([demo_labels] + [pushes.expert_labels(array(w[3]), array(w[4])) for w in s]),
        )
        for s in so_far
    ]
    states, expert = [], []
    for i, (f, (o, y)) in enumerate(zip(fits, truth)):
        mine_o, mine_y = array(f[3]), array(f[4])
        same_states = mine_o.shape == o.shape and np.allclose(sorted_rows(mine_o), sorted_rows(o), atol=1e-9)
        rounds = ["", " and round 1", f" and rounds 1-{i}"][min(i, 2)]
        states.append(
            say(same_states, "", f"refit {i} got {f[2]} states, expected the {len(o)} of round 0{rounds}", "")
        )
        labels_ok = (
            same_states
            and mine_y.shape == y.shape
            and np.allclose(sorted_rows(mine_o, mine_y), sorted_rows(o, y), atol=1e-6)
        )
        expert.append(
            say(
                labels_ok,
                "",
                f"refit {i}'s labels are not the stabilised expert's in the visited states (expert_labels(w.steps, "
                "w.obs)): the expert labels, the learner only acts",
                "",
            )
        )
    test = pushes.push_set(ref["test_seed"], n=8)

    def outcome():
        mine = survives(got, test)
        best = survives(ref, test)
        return say(
            within(mine, best - SURVIVAL_SLACK, scale=SURVIVAL_SLACK, at_least=True),
            "the final policy survives the grader's pushes as often as the reference's",
            f"your final policy survives {mine:.0%} of 8 grader-drawn pushes in the grader's simulator, the "
            f"reference's {best:.0%} (at most 2 pushes fewer expected)",
            "survival",
        )

    drivers = [
        "the expert (policy None)" if e[1] is None else "the latest clone" if e[1] == k else "an older policy"
        for e, k in zip(walks, latest)
    ]
    used = [sorted(e[2] for e in walks[:2]), sorted(e[2] for e in walks[2:])]
    counts = [len(o) for o, _ in truth]
    returned = value(got, "policies")
    return [
        start,
        order,
        say(
            [e[1] for e in walks] == latest,
            "the learner drives: each walk gets the latest clone",
            f"the 4 walks were driven by {drivers}",
            "learner_drives",
        ),
        say(
            used == [[0, 1], [2, 3]],
            "round r walks each push of rounds[r-1] once",
            f"your rounds walked pushes {used} of the 4 given, expected [[0, 1], [2, 3]] (round 1: rounds[0], "
            "round 2: rounds[1])",
            "pushes",
        ),
        *tagged("aggregate", all_of(states, "every refit gets all the states so far", central=True, weight=2)),
        *tagged(
            "expert_labels", all_of(expert, "the stabilised expert labels every visited state", central=True, weight=2)
        ),
        say(
            value(got, "labels") == counts and returned == [f[1] for f in fits],
            "returns: the policies of every round and the cumulative label counts",
            f"your labels {value(got, 'labels')}, expected {counts}"
            + (
                ""
                if returned == [f[1] for f in fits]
                else "; your policies are not the 3 clones in order (π_0, π_1, π_2)"
            ),
            "returns",
            weight=0.5,
            central=False,
        ),
        *guard("the final policy under pushes", outcome, weight=2, central=True, rule="survival"),
    ]
