"""Public checks of lesson 02 (imitation learning of a humanoid walk). They teach; grading never trusts them."""

from labkit.selfcheck import expect, public_check

LAB_SHAPES = [(75, 1), (75,), (50, 75), (50,), (20, 50), (20,)]


@public_check("q1_gait_net")
def gait_net_layers(ns):
    """the lab's layer sizes: 1 -> 75 -> 50 -> 20"""
    import torch

    net = ns["make_gait_net"](1)
    shapes = [tuple(p.shape) for p in net.parameters()]
    expect(
        shapes == LAB_SHAPES,
        f"Parameter shapes are {shapes}: use Linear(n_inputs, 75), Linear(75, 50), Linear(50, 20), in that order.",
    )
    out = net(torch.zeros(3, 1))
    expect(tuple(out.shape) == (3, 20), "A batch of 3 times should give a (3, 20) output.")
    expect(
        [tuple(p.shape) for p in ns["make_gait_net"](6).parameters()][0] == (75, 6),
        "n_inputs sets the width of the first layer's input.",
    )


@public_check("q1_gait_net")
def gait_net_activations(ns):
    """LeakyReLU(0.01) after each hidden layer, nothing after the output"""
    import torch

    net = ns["make_gait_net"](1)
    with torch.no_grad():
        for i, p in enumerate(net.parameters()):
            p.fill_(0.0 if p.ndim == 1 else (-1.0 if i == 0 else 1.0))
        value = float(net(torch.ones(1, 1))[0, 0])
    # All-negative pre-activations: the slope of the leaky part decides the output.
    expect(
        abs(value - 75 * 50 * 0.01 * 0.01 * -1.0) < 1e-6,
        "With every first-layer weight -1 the hidden units are negative: their output must be 0.01 × "
        "the input (LeakyReLU with negative_slope=0.01), and the last layer must stay linear.",
    )


@public_check("q2_fit_gait")
def fit_gait_learns_a_line(ns):
    """full-batch training of a tiny net on a line"""
    import torch

    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(1, 8), torch.nn.Tanh(), torch.nn.Linear(8, 2))
    x = torch.linspace(-1, 1, 16)[:, None]
    y = torch.cat([2 * x, -x], dim=1)
    with torch.no_grad():
        initial = float(torch.mean((net(x) - y) ** 2))
    losses = ns["fit_gait"](net, x, y, epochs=200, lr=1e-2)
    expect(isinstance(losses, list) and len(losses) == 200, "Return a list with one loss per epoch.")
    expect(all(isinstance(v, float) for v in losses), "Store plain floats: loss.item().")
    expect(
        abs(losses[0] - initial) < 1e-5 * max(1.0, initial),
        "losses[0] should be the mean squared error of the untrained net on all samples (the loss "
        "computed before the first update, averaged over samples and joints).",
    )
    expect(
        losses[-1] < 0.05 * losses[0],
        "The loss should fall by far more than 20× in 200 Adam steps: "
        "zero the gradients, backward, step — every epoch.",
    )


def _reference_adam(x, y, epochs, lr, final_lr=None):
    """A tiny Linear(1, 1) trained by the card's loop, from the same seed as the student's."""
    import torch

    torch.manual_seed(0)
    ref = torch.nn.Linear(1, 1)
    opt = torch.optim.Adam(ref.parameters(), lr=lr)
    sched = (
        torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs, eta_min=final_lr)
        if final_lr is not None
        else None
    )
    for _ in range(epochs):
        opt.zero_grad()
        torch.mean((ref(x) - y) ** 2).backward()
        opt.step()
        if sched is not None:
            sched.step()
    return ref


@public_check("q2_fit_gait")
def fit_gait_steps(ns):
    """one full-batch Adam step per epoch, gradients zeroed each time"""
    import torch

    x, y = torch.linspace(-1, 1, 8)[:, None], torch.linspace(1, -2, 8)[:, None]
    torch.manual_seed(0)
    net = torch.nn.Linear(1, 1)
    ns["fit_gait"](net, x, y, epochs=30, lr=0.05)
    ref = _reference_adam(x, y, 30, 0.05)
    same = all(torch.allclose(a, b, atol=1e-5) for a, b in zip(net.parameters(), ref.parameters()))
    expect(
        same,
        "After 30 epochs at a constant lr the weights differ from the card's loop: each epoch, "
        "zero the gradients, compute the MSE on the whole batch, backward, one Adam step.",
    )


@public_check("q2_fit_gait")
def fit_gait_schedule(ns):
    """final_lr: a cosine learning-rate schedule, stepped every epoch"""
    import math

    import torch

    torch.manual_seed(0)
    net = torch.nn.Linear(1, 1)
    x, y = torch.ones(4, 1), torch.zeros(4, 1)
    lrs, original = [], torch.optim.Adam.__dict__["step"]

    def spy(self, *args, **kwargs):  # the learning rate each Adam step really used
        lrs.append(float(self.param_groups[0]["lr"]))
        return original(self, *args, **kwargs)

    torch.optim.Adam.step = spy
    try:
        ns["fit_gait"](net, x, y, epochs=50, lr=1e-2, final_lr=1e-4)
    finally:
        torch.optim.Adam.step = original
    want = [1e-4 + (1e-2 - 1e-4) * (1 + math.cos(math.pi * e / 50)) / 2 for e in range(50)]
    expect(len(lrs) == 50, f"fit_gait took {len(lrs)} torch.optim.Adam steps in 50 epochs: one per epoch.")
    bad = next((e for e in range(50) if abs(lrs[e] - want[e]) > 1e-6 * want[e]), None)
    expect(
        bad is None,
        ""
        if bad is None
        else f"Epoch {bad} used lr = {lrs[bad]:.6g}, the cosine from lr = 0.01 to final_lr = 1e-4 gives "
        f"{want[bad]:.6g}: build torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=epochs, "
        "eta_min=final_lr) and step it once per epoch, after the optimizer step.",
    )
    ref = _reference_adam(x, y, 50, 1e-2, 1e-4)
    same = all(torch.allclose(a, b, atol=1e-6) for a, b in zip(net.parameters(), ref.parameters()))
    expect(same, "The learning rates are right but the weights differ from the card's loop after 50 epochs.")


@public_check("q2_fit_gait")
def fit_gait_schedule_to_zero(ns):
    """final_lr = 0.0 is a schedule too: the cosine down to zero"""
    import torch

    lrs, original = [], torch.optim.Adam.__dict__["step"]

    def spy(self, *args, **kwargs):
        lrs.append(float(self.param_groups[0]["lr"]))
        return original(self, *args, **kwargs)

    torch.optim.Adam.step = spy
    try:
        ns["fit_gait"](torch.nn.Linear(1, 1), torch.ones(4, 1), torch.zeros(4, 1), epochs=10, lr=1e-2, final_lr=0.0)
    finally:
        torch.optim.Adam.step = original
    expect(
        len(lrs) == 10 and lrs[-1] < 1e-3,
        f"With final_lr = 0.0 the last of 10 epochs used lr = "
        f"{lrs[-1] if lrs else None}, the cosine to zero gives 0.000245: 0.0 is a number, not None — test "
        "`final_lr is not None`, never `if final_lr:`.",
    )


@public_check("q3_phase_features")
def phase_features_values(ns):
    """sin/cos harmonics of the phase"""
    import math

    import torch

    f = ns["phase_features"]
    t = torch.tensor([0.0, 0.25, 0.1])
    out = f(t, 1.0, 2)
    expect(tuple(out.shape) == (3, 4), "For N times and K harmonics return an (N, 2K) tensor.")
    expect(
        torch.allclose(out[0], torch.tensor([0.0, 0.0, 1.0, 1.0]), atol=1e-6),
        "At t = 0 every sine is 0 and every cosine 1: order the columns [sin k=1..K, cos k=1..K].",
    )
    expect(
        torch.allclose(out[1], torch.tensor([1.0, 0.0, 0.0, -1.0]), atol=1e-6),
        "At a quarter period, sin(2π·1·t/T) = 1 and cos(2π·2·t/T) = -1.",
    )
    shifted = f(t + 2.5, 2.5, 3)
    expect(torch.allclose(f(t, 2.5, 3), shifted, atol=1e-5), "The features must repeat every period.")
    expect(
        abs(float(f(torch.tensor([0.3]), 2.0, 1)[0, 0]) - math.sin(2 * math.pi * 0.3 / 2.0)) < 1e-6,
        "The angle is 2π k t / period.",
    )


@public_check("q4_walking_gait")
def walking_gait_uses_the_network(ns):
    """encode, predict with lesson_net, undo the normalisation (a known network swapped in)"""
    import math

    import numpy as np
    import torch

    h, period = int(ns["HARMONICS"]), float(ns["T"])
    net = torch.nn.Linear(2 * h, 20)
    with torch.no_grad():  # every output = 1 + the sum of the phase features (whatever their order)
        net.weight.fill_(1.0)
        net.bias.fill_(1.0)
    mean, std = torch.full((20,), 0.5), torch.full((20,), 2.0)
    missing = object()
    saved = {k: ns.get(k, missing) for k in ("lesson_net", "q_mean", "q_std")}
    ns.update(lesson_net=net, q_mean=mean, q_std=std)
    try:
        t = np.array([0.0, period / 4, period / 2])
        q = ns["walking_gait"](t)
    finally:
        for k, v in saved.items():
            ns.pop(k, None) if v is missing else ns.__setitem__(k, v)
    expect(isinstance(q, np.ndarray) and q.shape == (3, 20), "walking_gait(t) returns an (N, 20) numpy array.")
    feature_sum = [
        sum(math.sin(2 * math.pi * k * s / period) + math.cos(2 * math.pi * k * s / period) for k in range(1, h + 1))
        for s in t
    ]
    want = (1.0 + np.array(feature_sum))[:, None] * 2.0 + 0.5
    expect(
        np.allclose(q, want, atol=1e-4),
        "With lesson_net replaced by a known network (output 1 + the sum of its inputs) and q_mean = 0.5, "
        "q_std = 2, walking_gait gave " + np.array2string(q[:, 0], precision=3) + " at t = 0, T/4, T/2 "
        "for joint 0: feed phase_features(t, T, HARMONICS) to lesson_net, then × q_std + q_mean.",
    )


@public_check("q4_walking_gait")
def walking_gait_reads_the_globals(ns):
    """T and HARMONICS read when called: T = 1.25 s, 5 harmonics, a known network"""
    import numpy as np
    import torch

    net = torch.nn.Linear(10, 20)
    with torch.no_grad():  # output = the sum of the phase features (whatever their order): 1 at t = T/4 for K = 5
        net.weight.fill_(1.0)
        net.bias.zero_()
    missing = object()
    swap = dict(lesson_net=net, q_mean=torch.zeros(20), q_std=torch.ones(20), T=1.25, HARMONICS=5)
    saved = {k: ns.get(k, missing) for k in swap}
    ns.update(swap)
    try:
        q = np.asarray(ns["walking_gait"](np.array([0.3125])), dtype=float)
    finally:
        for k, v in saved.items():
            ns.pop(k, None) if v is missing else ns.__setitem__(k, v)
    expect(
        q.shape == (1, 20) and np.allclose(q, 1.0, atol=1e-4),
        "With T = 1.25 s, HARMONICS = 5 and a network that outputs the sum of its inputs, t = T/4 should give 1 "
        "for every joint: read T and HARMONICS (and lesson_net, q_mean, q_std) from the globals when called.",
    )


@public_check("q4_walking_gait")
def walking_gait_outputs(ns):
    """joint angles in rad, close to the training samples, no kick at the wrap"""
    import numpy as np

    gait = ns["walking_gait"]
    data = ns["data"]
    q = np.asarray(gait(data.t))
    expect(q.shape == (len(data.t), 20), "walking_gait(t) returns an (N, 20) numpy array for N times.")
    rmse = float(np.degrees(np.sqrt(np.mean((q - data.q) ** 2))))
    expect(
        rmse < 1.0,
        f"Your trained gait is {rmse:.2f}° RMSE from the training samples. If the check above "
        "passes, walking_gait is right and the training is not: look at q1-q3's checks.",
    )
    ends = np.asarray(gait(np.array([data.period - 1e-6, 0.0])))
    expect(np.degrees(np.abs(ends[0] - ends[1]).max()) < 0.2, "The end of the cycle should meet its start.")


@public_check("q5_policy_inputs")
def policy_inputs_of_a_known_state(ns):
    """phase features of φ·T, then 10·roll, 10·pitch, roll rate, pitch rate"""
    import math

    import numpy as np
    import torch

    h = int(ns["HARMONICS"])
    obs = np.array([[0.25, 0.01, -0.02, 0.3, -0.4]])
    x = ns["policy_inputs"](obs)
    expect(
        isinstance(x, torch.Tensor) and tuple(x.shape) == (1, 2 * h + 4) and x.dtype == torch.float32,
        f"policy_inputs of a (1, 5) numpy array should be a float32 tensor (1, {2 * h + 4}).",
    )
    want = (
        [math.sin(2 * math.pi * k * 0.25) for k in range(1, h + 1)]
        + [math.cos(2 * math.pi * k * 0.25) for k in range(1, h + 1)]
        + [0.1, -0.2, 0.3, -0.4]
    )
    expect(
        torch.allclose(x[0], torch.tensor(want), atol=1e-5),
        f"At phase 0.25, roll 0.01, pitch -0.02, rates 0.3, "
        f"-0.4 you gave {np.round(x[0].tolist(), 3).tolist()}: sin columns, cos columns of φ·T, then the attitude × "
        "[10, 10, 1, 1].",
    )
    expect(
        torch.allclose(ns["policy_inputs"](torch.as_tensor(obs, dtype=torch.float32)), x, atol=1e-6),
        "A tensor input must give the same inputs as a numpy one.",
    )


@public_check("q5_policy_inputs")
def policy_inputs_read_the_globals(ns):
    """T and HARMONICS read when called: a cycle of T = 0.8 s, 5 harmonics"""
    import math

    import numpy as np
    import torch

    obs = np.array([[0.25, 0.0, 0.0, 0.0, 0.0]])
    saved = {k: ns[k] for k in ("T", "HARMONICS")}
    ns.update(T=0.8, HARMONICS=5)
    try:
        x = ns["policy_inputs"](torch.as_tensor(obs, dtype=torch.float32))
    finally:
        ns.update(saved)
    expect(
        tuple(x.shape) == (1, 14), f"With HARMONICS = 5 the inputs have 2·5 + 4 = 14 columns, yours {tuple(x.shape)}."
    )
    want = [math.sin(2 * math.pi * k * 0.25) for k in range(1, 6)] + [
        math.cos(2 * math.pi * k * 0.25) for k in range(1, 6)
    ]
    expect(
        torch.allclose(x[0, :10].double(), torch.tensor(want, dtype=torch.float64), atol=1e-5),
        "With T = 0.8 s, phase 0.25 is the time 0.25 · 0.8 = 0.2 s into the cycle, and its features are those "
        "of a quarter period: scale the phase to a time (× T) before phase_features(·, T, HARMONICS).",
    )


@public_check("q6_clone_expert")
def clone_normalises_and_fits_once(ns):
    """labels normalised per joint with their own mean and std, one fit_gait call"""
    import numpy as np

    rng = np.random.default_rng(0)
    obs, labels = rng.uniform(0, 1, (40, 5)), rng.normal(2.0, 0.5, (40, 20))
    calls, original = [], ns["fit_gait"]
    ns["fit_gait"] = lambda net, inputs, targets, epochs, **kw: (
        calls.append((targets, epochs, kw)) or original(net, inputs, targets, epochs, **kw)
    )
    try:
        policy = ns["clone_expert"](obs, labels, 5)
    finally:
        ns["fit_gait"] = original
    expect(len(calls) == 1, f"clone_expert called fit_gait {len(calls)} times: once, on all the pairs.")
    y = calls[0][0].detach().numpy()
    expect(
        np.allclose(y.mean(0), 0, atol=1e-4) and np.allclose(y.std(0, ddof=1), 1, atol=1e-3),
        "fit_gait's targets should be (labels - mean) / std with the labels' own per-joint mean and std.",
    )
    expect(calls[0][2] == {"lr": 1e-2, "final_lr": 1e-5}, f"fit_gait got {calls[0][2]}: lr=1e-2, final_lr=1e-5.")
    out = policy(obs[0])
    expect(
        np.shape(out) == (20,) and abs(float(np.mean(out)) - 2.0) < 1.0,
        "The returned policy maps one observation (5,) to 20 targets in rad (× std + mean undone).",
    )


@public_check("q6_clone_expert")
def clone_is_seeded_and_floors_the_std(ns):
    """torch seeded with `seed` right before the network; a joint that never moves"""
    import numpy as np
    import torch

    rng = np.random.default_rng(1)
    obs, labels = rng.uniform(0, 1, (30, 5)), rng.normal(0.0, 0.3, (30, 20))
    labels[:, 3] = 0.25  # a joint that never moves: std 0
    inits, original = [], ns["fit_gait"]

    def spy(net, inputs, targets, epochs, **kw):
        inits.append([p.detach().clone() for p in net.parameters()])
        return original(net, inputs, targets, epochs, **kw)

    ns["fit_gait"] = spy
    try:
        policy = ns["clone_expert"](obs, labels, 2, seed=5)
    finally:
        ns["fit_gait"] = original
    torch.manual_seed(5)
    want = [p.detach() for p in ns["make_gait_net"](2 * int(ns["HARMONICS"]) + 4).parameters()]
    expect(
        len(inits) == 1 and all(torch.equal(a, b) for a, b in zip(inits[0], want)),
        "The network's initial weights differ from torch.manual_seed(seed) followed by make_gait_net(...): seed "
        "torch right before building the network.",
    )
    std = torch.as_tensor(policy.std).double()
    expect(
        abs(float(std[3]) - 1e-3) < 1e-9,
        f"A joint whose labels never change has std 0; yours is {float(std[3]):.3g}: floor the std at 1e-3.",
    )


@public_check("q7_dagger")
def dagger_steps_with_stand_ins(ns):
    """who drives, who labels, what is aggregated (cheap stand-ins for the walks)"""
    import numpy as np

    from labkit.humanoid.pushes import Walk

    fits, walks, order = [], [], []

    class Clone:  # a stand-in policy: which fit made it
        def __init__(self, i):
            self.i = i

    def fake_walk(policy, push, *a, **k):
        order.append("walk")
        walks.append((policy, push))
        return Walk(True, None, np.arange(4), np.full((4, 5), float(push)), np.full((4, 20), -1.0), [])

    def fake_clone(obs, labels, *a, **k):
        order.append("fit")
        fits.append((np.asarray(obs), np.asarray(labels)))
        return Clone(len(fits) - 1)

    fakes = {
        "walk": fake_walk,
        "expert_labels": lambda steps, obs, *a, **k: np.full((len(obs), 20), 7.0),
        "clone_expert": fake_clone,
    }
    saved = {k: ns[k] for k in fakes}
    ns.update(fakes)
    try:
        out = ns["dagger"](np.zeros((3, 5)), np.zeros((3, 20)), [[1, 2], [3, 4]], 1)
    finally:
        ns.update(saved)
    expect(
        order == ["fit", "walk", "walk", "fit", "walk", "walk", "fit"],
        f"Your calls were {order}: π_0 = a fit of the demonstrations first, then each round its walks and one refit.",
    )
    expect(
        [sorted(w[1] for w in walks[:2]), sorted(w[1] for w in walks[2:])] == [[1, 2], [3, 4]],
        f"The walks used pushes {[w[1] for w in walks]}: round r walks each push of rounds[r - 1] once.",
    )
    expect(all(w[0] is not None for w in walks), "A walk got policy=None (the expert drives): the learner must drive.")
    expect(
        [getattr(w[0], "i", None) for w in walks] == [0, 0, 1, 1],
        "Each round's walks must be driven by the latest clone: round 1 by π_0, round 2 by π_1.",
    )
    expect(
        [len(f[0]) for f in fits] == [3, 11, 19],
        f"The fits got {[len(f[0]) for f in fits]} states: every refit "
        "gets all the data so far (the demonstrations included), here [3, 11, 19].",
    )
    expect(
        np.all(fits[-1][1][:3] == 0.0) and np.sum(fits[-1][1] == 7.0) == 16 * 20 if len(fits[-1][1]) == 19 else False,
        "The refit's labels for the learner's states must come from expert_labels, "
        "not from what the learner did (w.action).",
    )
    expect(
        isinstance(out, dict) and out.get("labels") == [3, 11, 19],
        "Return {'policies': ..., 'labels': [3, 11, 19]} here: the cumulative number of labels after each round.",
    )
    expect(
        [getattr(p, "i", None) for p in out.get("policies", [])] == [0, 1, 2],
        "out['policies'] should hold π_0, π_1, π_2: the clone of every round, in order.",
    )
