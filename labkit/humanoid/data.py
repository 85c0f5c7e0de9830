"""The lesson's gait data and the yardsticks of a learned gait (provided code, no exercise inside).

The lab's set-up: one steady-state gait cycle of the expert sampled every 8 ms as
(time -> 20 joint angles in rad). The held-out grid is the expert at the points halfway between
the training samples. A learned gait is any function `gait(t) -> (len(t), 20)` of the time in the
cycle, t in [0, period).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np

from labkit.humanoid.expert import WalkingExpert
from labkit.humanoid.sim import Rollout, Simulator

Gait = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class GaitData:
    t: np.ndarray  # (N,) training times in [0, period) (s)
    q: np.ndarray  # (N, 20) joint angles (rad)
    t_heldout: np.ndarray  # (N,) times halfway between the training samples (s)
    q_heldout: np.ndarray  # (N, 20) the expert there (rad)
    period: float  # cycle duration (s)


def gait_dataset(expert: WalkingExpert | None = None, dt: float = 0.008) -> GaitData:
    """One cycle every `dt` seconds plus the held-out midpoints (about half a second to compute)."""
    expert = expert or WalkingExpert()
    t, q = expert.gait_cycle(dt)
    th, qh = expert.gait_cycle(dt, offset=dt / 2)
    return GaitData(t, q, th, qh, expert.cycle_period)


def heldout_rmse_deg(gait: Gait, data: GaitData) -> float:
    """Root-mean-square joint error on the held-out grid, over all 20 joints (degrees)."""
    err = np.asarray(gait(data.t_heldout), float) - data.q_heldout
    return float(np.degrees(np.sqrt(np.mean(err**2))))


def wrap_jump_deg(gait: Gait, period: float) -> float:
    """Largest joint difference between the end of a cycle and its start (degrees): a looped gait
    feels it as a kick every cycle. The end is taken a microsecond before the period."""
    ends = np.asarray(gait(np.array([period - 1e-6, 0.0])), float)
    return float(np.degrees(np.abs(ends[0] - ends[1]).max()))


def play_gait(
    gait: Gait | np.ndarray, expert: WalkingExpert | None = None, simulator: Simulator | None = None, **play_kwargs
) -> Rollout:
    """Walk the robot with a learned cycle looped over the walk's steady-state steps.

    `gait` is a function of the cycle time or its values (P, 20) at the control rate
    (t = 0, 0.01, ..., period - 0.01). The start-up and stopping steps stay the expert's.
    Keyword arguments go to `Simulator.play` (push, render_every, ...).
    """
    expert = expert or WalkingExpert()
    simulator = simulator or Simulator(expert.robot)
    if callable(gait):
        t = np.arange(int(round(expert.cycle_period / expert.gait.control_dt))) * expert.gait.control_dt
        gait = gait(t)
    targets = expert.splice_cycle(np.asarray(gait, float))
    return simulator.play(targets, expert.initial_pelvis(), expert.gait.control_dt, **play_kwargs)


@functools.lru_cache(maxsize=1)
def _yardstick() -> tuple:
    expert = WalkingExpert()
    sim = Simulator(expert.robot)
    return expert, sim, sim.play(expert.trajectory()[1], expert.initial_pelvis())


def gait_measures(
    times: np.ndarray,
    q_times: np.ndarray,
    q_control: np.ndarray,
    ends: np.ndarray,
    period: float = 1.0,
    control_dt: float = 0.01,
) -> tuple[float, float, Rollout, float]:
    """A learned cycle's yardsticks from its joint targets (rad) against the default expert (built once per
    process): at the cycle times `times` (N,) -> `q_times` (N, 20): the RMSE (deg); at the cycle's end and
    start -> `ends` (2, 20): the wrap jump (deg); at the control rate -> `q_control` (P, 20): the looped walk
    and its distance as a share of the expert's own walk. `period` and `control_dt` are what the caller
    sampled at: they must be the expert's. Returns (rmse_deg, jump_deg, walk, distance_ratio)."""
    expert, sim, expert_walk = _yardstick()
    assert abs(expert.cycle_period - period) < 1e-12 and expert.gait.control_dt == control_dt
    truth = np.array([expert.joint_targets(expert.cycle_start + s) for s in times])
    rmse, jump = np.degrees(np.sqrt(np.mean((q_times - truth) ** 2))), np.degrees(np.abs(ends[0] - ends[1]).max())
    walk = play_gait(q_control, expert, sim)
    return rmse, jump, walk, float(walk.distance / expert_walk.distance)


def lesson_scheme(
    make_net: Callable,
    fit: Callable,
    features: Callable,
    data: GaitData,
    n_features: int,
    epochs: int = 300,
    seed: int = 0,
):
    """The lesson's scheme (section 3): per-joint normalised targets, a cosine schedule from lr 1e-2 to 1e-5.
    `make_net(n_features)` is trained by `fit(net, features(t), targets, epochs, lr=, final_lr=)` on the
    lab's samples; `features(t)` maps the float32 times (N,) to (N, n_features). Returns (net, q_mean, q_std)."""
    import torch

    t, q = (torch.as_tensor(np.asarray(v), dtype=torch.float32) for v in (data.t, data.q))
    q_mean, q_std = q.mean(0), q.std(0).clamp_min(1e-3)
    torch.manual_seed(seed)
    net = make_net(n_features)
    fit(net, features(t), (q - q_mean) / q_std, epochs, lr=1e-2, final_lr=1e-5)
    return net, q_mean, q_std
