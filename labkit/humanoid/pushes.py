"""Closed-loop walking under random pushes: the push set, survival rollouts, expert labels and the
survival-vs-labels experiment (provided code, no exercise inside).

A *policy* here is any function `policy(obs) -> (20,)` joint targets of the 5-number observation of
`labkit.humanoid.stabilized` (phase in [0, 1), torso roll, pitch (rad), roll rate, pitch rate
(rad/s)). It drives the walk's steady-state steps; the stabilised expert starts the walk.

A walk under a push is cut `settle` seconds after the push ends: a walker still upright then has
absorbed it (the walk's later steps are the same cycle again), and a walk costs a third as much.
Survives = not fallen (pelvis above `FallLimits.min_height`, tilt below `max_tilt_deg`) until the cut.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from labkit.humanoid.sim import Push, Simulator
from labkit.humanoid.stabilized import OBS_NAMES, StabilizedExpert

Policy = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PushConfig:
    n_pushes: int = 20  # pushes in a test set (one walk each)
    max_newtons: float = 10.0  # magnitudes uniform in [min_newtons, max_newtons]
    min_newtons: float = 2.0
    duration: float = 0.1  # s
    earliest: float = 1.0  # s after the first steady-state step
    window: float = 5.0  # push times uniform in [earliest, earliest + window] after it
    settle: float = 2.5  # s simulated after the push ends


def push_set(
    seed: int, config: PushConfig = PushConfig(), stabilized: StabilizedExpert | None = None, n: int | None = None
) -> list[Push]:
    """`n` (default config.n_pushes) pushes drawn from `seed`: time, direction (uniform angle in the
    horizontal plane) and magnitude per walk. The same seed gives the same set to every walker."""
    stabilized = stabilized or _default_expert()
    rng = np.random.default_rng(seed)
    t0 = stabilized.k_begin * stabilized.control_dt + config.earliest
    pushes = []
    for _ in range(config.n_pushes if n is None else n):
        t = float(rng.uniform(t0, t0 + config.window))
        angle, f = rng.uniform(0, 2 * np.pi), rng.uniform(config.min_newtons, config.max_newtons)
        pushes.append(Push(round(t, 2), (float(f * np.cos(angle)), float(f * np.sin(angle))), config.duration))
    return pushes


class NetPolicy:
    """A network policy: obs (5,) or (N, 5) -> joint targets net(inputs(obs)) * std + mean, as numpy
    (20,) or (N, 20). `inputs` maps observations (N, 5) to the network's input tensor."""

    def __init__(self, net, mean, std, inputs: Callable):
        self.net, self.mean, self.std, self.inputs = net, mean, std, inputs

    def __call__(self, obs) -> np.ndarray:
        import torch

        obs = np.asarray(obs, float)
        with torch.no_grad():
            out = (self.net(self.inputs(obs.reshape(-1, len(OBS_NAMES)))) * self.std + self.mean).double().numpy()
        return out[0] if obs.ndim == 1 else out


_EXPERT: list = []


def _default_expert() -> StabilizedExpert:
    """One stabilised expert per process (its pattern takes about a second to compute)."""
    if not _EXPERT:
        _EXPERT.append(StabilizedExpert())
    return _EXPERT[0]


@dataclass
class Walk:
    survived: bool
    fall_time: float | None
    steps: np.ndarray  # (M,) control steps the policy drove (k)
    obs: np.ndarray  # (M, 5) the observations it saw there
    action: np.ndarray  # (M, 20) what drove the robot
    frames: list


def walk(
    policy: Policy | None,
    push: Push | None,
    stabilized: StabilizedExpert | None = None,
    simulator: Simulator | None = None,
    config: PushConfig = PushConfig(),
    render_every: int = 0,
    n_steps: int | None = None,
    noise: float = 0.0,
    noise_seed: int = 0,
) -> Walk:
    """One walk: the stabilised expert starts it, `policy` (None: the expert) drives the steady-state
    steps, cut `config.settle` s after the push. Records every state the policy drove in.

    noise > 0 (rad) adds N(0, noise²) to every joint target the driver sends in the steady state, drawn
    from `noise_seed`: the *executed* targets are noisy (the robot's states differ from walk to walk,
    as a human demonstrator's would); `Walk.action` records them as executed."""
    rng = np.random.default_rng(noise_seed) if noise > 0 else None
    stabilized = stabilized or _default_expert()
    sim = simulator or Simulator(stabilized.expert.robot)
    dt = stabilized.control_dt
    if n_steps is None:
        end = (push.time + push.duration + config.settle) if push is not None else 8.0 + stabilized.k_begin * dt
        n_steps = int(round(end / dt))
    n_steps = min(n_steps, stabilized.k_end)
    log: dict = {"k": [], "obs": [], "action": []}

    def drive(k, s):
        obs = stabilized.observation(k, s)
        if policy is None or k < stabilized.k_begin:
            action = stabilized.act(k, obs)
        else:
            action = np.asarray(policy(obs), float).reshape(-1)
        if rng is not None and k >= stabilized.k_begin:
            action = action + rng.normal(0.0, noise, action.shape)
        if k >= stabilized.k_begin:
            log["k"].append(k)
            log["obs"].append(obs)
            log["action"].append(action)
        return action

    result = sim.run_policy(
        drive,
        n_steps,
        stabilized.pattern[0],
        stabilized.expert.initial_pelvis(),
        dt,
        push=push,
        render_every=render_every,
    )
    return Walk(
        not result.fell,
        result.fall_time,
        np.array(log["k"], int),
        np.array(log["obs"], float).reshape(-1, len(OBS_NAMES)),
        np.array(log["action"], float).reshape(-1, 20),
        result.frames,
    )


def expert_labels(steps: np.ndarray, obs: np.ndarray, stabilized: StabilizedExpert | None = None) -> np.ndarray:
    """What the stabilised expert would command in each recorded state: (M,) steps, (M, 5) obs -> (M, 20).
    It can be asked in any state, including ones its own walks never visit."""
    stabilized = stabilized or _default_expert()
    return np.array([stabilized.act(int(k), o) for k, o in zip(steps, np.asarray(obs, float))]).reshape(-1, 20)


def survival(
    policy: Policy | None,
    pushes: list[Push],
    stabilized: StabilizedExpert | None = None,
    simulator: Simulator | None = None,
    config: PushConfig = PushConfig(),
    progress: bool = False,
) -> float:
    """Share of the pushes the walker survives (each push: one walk)."""
    stabilized = stabilized or _default_expert()
    sim = simulator or Simulator(stabilized.expert.robot)
    if progress:
        from tqdm.auto import tqdm

        pushes = tqdm(pushes, desc="pushes", leave=False)
    return float(np.mean([walk(policy, p, stabilized, sim, config).survived for p in pushes]))


def time_indexed(stabilized: StabilizedExpert | None = None, gait: Callable | None = None) -> Policy:
    """The open-loop walker as a policy of the phase only: the expert's cycle (or `gait(t) -> (N, 20)`
    of the cycle time t in s) at the observed phase; torso attitude ignored."""
    stabilized = stabilized or _default_expert()
    period = stabilized.expert.cycle_period
    steps = int(round(period / stabilized.control_dt))
    cycle = (
        stabilized.pattern[stabilized.k_begin : stabilized.k_begin + steps]
        if gait is None
        else np.asarray(gait(np.arange(steps) * stabilized.control_dt), float)
    )
    return lambda obs: cycle[int(round(float(obs[0]) * steps)) % steps]


def demonstrations(
    n_walks: int,
    pushes: list[Push] | None,
    stabilized: StabilizedExpert | None = None,
    simulator: Simulator | None = None,
    config: PushConfig = PushConfig(),
    noise: float = 0.0,
    seed: int = 0,
):
    """(steps (M,), obs (M, 5), expert labels (M, 20)) of `n_walks` expert walks that stayed upright:
    clean walks of 8 s of steady state (pushes None), or walks pushed by pushes[0], pushes[1], ... in
    order, skipping a push the expert falls under (a fallen demonstration teaches the fall).

    The simulator is deterministic: without noise every clean walk is the same walk. With noise > 0
    (rad) the expert executes its targets plus N(0, noise²) (walk i's draws from seed (seed, i)), so
    the walks differ; the labels are always the expert's noise-free targets in the visited states."""
    out, tried = ([], [], []), 0
    while len(out[0]) < n_walks:
        if pushes is not None and tried >= len(pushes):
            raise RuntimeError(
                f"the expert fell under {tried - len(out[0])} of the {tried} pushes: "
                f"give more than {len(pushes)} pushes for {n_walks} walks"
            )
        push = None if pushes is None else pushes[tried]
        noise_seed = int(np.random.SeedSequence([seed, tried]).generate_state(1)[0])
        w = walk(None, push, stabilized, simulator, config, noise=noise, noise_seed=noise_seed)
        tried += 1
        if w.survived:
            labels = w.action if noise == 0 else expert_labels(w.steps, w.obs, stabilized)
            for acc, v in zip(out, (w.steps, w.obs, labels)):
                acc.append(v)
    return tuple(np.concatenate(v) for v in out)


def survival_table(
    curves: dict,
    pushes: list[Push],
    stabilized: StabilizedExpert | None = None,
    simulator: Simulator | None = None,
    config: PushConfig = PushConfig(),
) -> dict:
    """The experiment: {walker: [(labels, policy), ...]} -> {walker: [(labels, survival), ...]},
    every policy walked once under each push of the same set (None: the stabilised expert)."""
    from tqdm.auto import tqdm

    stabilized = stabilized or _default_expert()
    sim = simulator or Simulator(stabilized.expert.robot)
    jobs = [(name, n, p) for name, points in curves.items() for n, p in points]
    table: dict = {name: [] for name in curves}
    for name, n, policy in tqdm(jobs, desc="survival under pushes"):
        table[name].append((int(n), survival(policy, pushes, stabilized, sim, config)))
    return table
