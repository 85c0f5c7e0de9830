"""Lesson 02 benchmark: fitting the expert's gait cycle, the lab's scheme against the lesson's.

Trains on the lab's data (one cycle of the walking expert sampled every 8 ms), measures the
held-out RMSE on the points halfway between the samples and the wrap-around jump (the kick a
looped gait gets every cycle), against wall-clock training seconds, for
  - lab:      raw time input, targets in rad, full-batch Adam at Keras' default lr (the CT-213 lab);
  - naive:    a 5-harmonic sin/cos phase encoding, otherwise the lab's scheme;
  - no-phase: raw time with input/output normalisation and a cosine learning-rate schedule;
  - lesson:   phase encoding + normalisation + cosine schedule (what the lesson teaches),
then plays the lab's and the lesson's learned cycles on the MuJoCo robot and times the simulation
and the video rendering. Goal: held-out RMSE <= 0.3 deg and wrap jump <= 0.2 deg within 5 s.

    MUJOCO_GL=egl python benchmarks/gait_fit.py
Last line: one JSON object with the headline figures.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import torch
from tqdm.auto import tqdm

from labkit.humanoid import Simulator, WalkingExpert, save_video
from labkit.humanoid.data import gait_dataset, heldout_rmse_deg, play_gait, wrap_jump_deg


@dataclass
class Args:
    seed: int = 0  # torch seed of every network
    threads: int = 1  # torch threads: a 1->75->50->20 net is slower on more
    lab_lr: float = 1e-3  # Keras' default Adam learning rate, used by the lab
    lab_checkpoints: tuple = (1000, 3000, 10_000, 30_000)  # lab epochs measured (30 k = the lab's)
    naive_harmonics: int = 5  # sin/cos harmonics of the naive encoding
    naive_checkpoints: tuple = (1000, 3000, 10_000)
    lesson_harmonics: int = 3  # sin/cos harmonics of the lesson's phase encoding
    lesson_lr: float = 1e-2  # peak learning rate with normalised targets
    final_lr: float = 1e-5  # end of the cosine schedule
    lesson_budgets: tuple = (100, 300, 1000, 3000)  # epochs; the schedule spans each budget
    lesson_epochs: int = 1000  # the lesson notebook's budget: the headline row
    target_rmse_deg: float = 0.3  # goal on the held-out grid
    target_jump_deg: float = 0.2  # goal on the wrap-around jump
    target_seconds: float = 5.0  # ... within this much training time
    render_frames: int = 40  # frames rendered to time the video
    render_size: tuple = (320, 240)


def gait_net(n_in: int) -> torch.nn.Module:
    """The lab's network: Linear(n_in->75) LeakyReLU(0.01) Linear(75->50) LeakyReLU(0.01) Linear(50->20)."""
    return torch.nn.Sequential(
        torch.nn.Linear(n_in, 75),
        torch.nn.LeakyReLU(0.01),
        torch.nn.Linear(75, 50),
        torch.nn.LeakyReLU(0.01),
        torch.nn.Linear(50, 20),
    )


def phase_features(t: torch.Tensor, period: float, harmonics: int) -> torch.Tensor:
    """[sin(2 pi k t / T), cos(2 pi k t / T)], k = 1..harmonics: periodic by construction."""
    angle = 2 * math.pi * t[:, None] / period * torch.arange(1, harmonics + 1, dtype=t.dtype)
    return torch.cat([torch.sin(angle), torch.cos(angle)], dim=1)


class FittedGait:
    """A trained network as a gait: numpy times (s) -> numpy joint angles (rad)."""

    def __init__(self, net, features, mean, std):
        self.net, self.features, self.mean, self.std = net, features, mean, std

    def __call__(self, t: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = self.features(torch.as_tensor(np.asarray(t), dtype=torch.float32))
            return (self.net(x) * self.std + self.mean).double().numpy()


def train(data, features, n_in, epochs_list, lr, normalise, schedule_epochs=None, final_lr=0.0, seed=0, desc=""):
    """Full-batch Adam on MSE; yields (epochs, train seconds, gait) at each of `epochs_list`."""
    torch.manual_seed(seed)
    x = features(torch.as_tensor(data.t, dtype=torch.float32))
    y = torch.as_tensor(data.q, dtype=torch.float32)
    mean = y.mean(0) if normalise else torch.zeros(20)
    std = y.std(0).clamp_min(1e-3) if normalise else torch.ones(20)  # constant joints: std 0
    y_n = (y - mean) / std
    net = gait_net(n_in)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    sched = (
        torch.optim.lr_scheduler.CosineAnnealingLR(opt, schedule_epochs, eta_min=final_lr) if schedule_epochs else None
    )
    seconds, done = 0.0, 0
    for target in epochs_list:
        start = time.perf_counter()
        for _ in range(target - done):
            opt.zero_grad()
            loss = torch.mean((net(x) - y_n) ** 2)
            loss.backward()
            opt.step()
            if sched is not None:
                sched.step()
        seconds += time.perf_counter() - start
        done = target
        yield target, seconds, FittedGait(net, features, mean, std)


def measure(rows, scheme, runs, data):
    for epochs, seconds, gait in runs:
        rmse, jump = heldout_rmse_deg(gait, data), wrap_jump_deg(gait, data.period)
        rows.append(dict(scheme=scheme, epochs=epochs, seconds=seconds, rmse=rmse, jump=jump, gait=gait))


def first_at_goal(rows, scheme, args):
    ok = [
        r
        for r in rows
        if r["scheme"] == scheme and r["rmse"] <= args.target_rmse_deg and r["jump"] <= args.target_jump_deg
    ]
    return min(ok, key=lambda r: r["seconds"]) if ok else None


def main(args: Args | None = None) -> dict:
    args = args or Args()
    torch.set_num_threads(args.threads)
    load = os.getloadavg()[0]
    expert = WalkingExpert()
    data = gait_dataset(expert)
    T = data.period

    def raw(t):
        return t[:, None]

    rows = []
    with tqdm(total=4, desc="training schemes") as bar:
        measure(rows, "lab", train(data, raw, 1, args.lab_checkpoints, args.lab_lr, False), data)
        bar.update()

        def naive(t):
            return phase_features(t, T, args.naive_harmonics)

        measure(
            rows,
            "naive",
            train(data, naive, 2 * args.naive_harmonics, args.naive_checkpoints, args.lab_lr, False),
            data,
        )
        bar.update()
        for budget in args.lesson_budgets:
            measure(
                rows,
                "no-phase",
                train(data, raw, 1, [budget], args.lesson_lr, True, budget, args.final_lr, args.seed),
                data,
            )
        bar.update()

        def lesson(t):
            return phase_features(t, T, args.lesson_harmonics)

        for budget in args.lesson_budgets:
            measure(
                rows,
                "lesson",
                train(
                    data,
                    lesson,
                    2 * args.lesson_harmonics,
                    [budget],
                    args.lesson_lr,
                    True,
                    budget,
                    args.final_lr,
                    args.seed,
                ),
                data,
            )
        bar.update()

    print(f"\nGait fit (load average {load:.1f} on {os.cpu_count()} cores, torch {args.threads} thread)")
    print(f"{'scheme':9s} {'epochs':>7s} {'train s':>8s} {'held-out RMSE °':>16s} {'wrap jump °':>12s}  goal")
    for r in rows:
        goal = r["rmse"] <= args.target_rmse_deg and r["jump"] <= args.target_jump_deg
        print(
            f"{r['scheme']:9s} {r['epochs']:7d} {r['seconds']:8.2f} {r['rmse']:16.3f} {r['jump']:12.3f}  "
            f"{'yes' if goal else 'no'}"
        )

    lab_final = [r for r in rows if r["scheme"] == "lab"][-1]
    lab_5s = max(
        (r for r in rows if r["scheme"] == "lab" and r["seconds"] <= args.target_seconds),
        key=lambda r: r["seconds"],
        default=rows[0],
    )
    lesson_goal = first_at_goal(rows, "lesson", args)
    lesson_pick = next(r for r in rows if r["scheme"] == "lesson" and r["epochs"] == args.lesson_epochs)

    # Playback: both learned cycles drive the robot over the walk's steady-state steps.
    sim = Simulator(expert.robot)
    _, q_expert = expert.trajectory()
    walk_expert = sim.play(q_expert, expert.initial_pelvis())
    walks = {name: play_gait(r["gait"], expert, sim) for name, r in (("lab", lab_final), ("lesson", lesson_pick))}
    print(
        f"\nPlayback ({expert.gait.n_steps} steps, learned cycle looped over steps "
        f"{expert.looped_steps()[0]}-{expert.looped_steps()[1] - 1})"
    )
    print(f"{'gait':9s} {'distance m':>10s} {'of expert':>10s} {'fell':>5s} {'x real time':>12s}")
    for name, w in (("expert", walk_expert), *walks.items()):
        print(
            f"{name:9s} {w.distance:10.3f} {w.distance / walk_expert.distance:10.1%} "
            f"{str(w.fell):>5s} {w.sim_seconds_per_second:12.1f}"
        )

    # Video cost: rendering frames with EGL and encoding them with imageio's bundled ffmpeg.
    width, height = args.render_size
    sim.reset(q_expert[0], expert.initial_pelvis())
    sim.render(width, height)  # first frame creates the GL context: not counted
    start = time.perf_counter()
    frames = []
    for k in range(args.render_frames):
        sim.data.ctrl[:] = q_expert[k]
        mujoco.mj_step(sim.model, sim.data, nstep=5)
        frames.append(sim.render(width, height))
    render_ms = (time.perf_counter() - start) / args.render_frames * 1e3
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        save_video(frames, os.path.join(tmp, "walk.mp4"), fps=25)
        encode_ms = (time.perf_counter() - start) / args.render_frames * 1e3
    print(f"\nVideo: {render_ms:.1f} ms to render and {encode_ms:.1f} ms to encode one {width}x{height} frame")

    print(f"\n{'figure':42s} {'lesson':>10s} {'lab (baseline)':>15s}")
    print(f"{'lesson: ' + str(args.lesson_epochs) + ' epochs; lab: 30 k epochs':42s}")
    print(f"{'held-out RMSE °':42s} {lesson_pick['rmse']:10.3f} {lab_final['rmse']:15.3f}")
    print(f"{'wrap jump °':42s} {lesson_pick['jump']:10.3f} {lab_final['jump']:15.3f}")
    print(f"{'training s':42s} {lesson_pick['seconds']:10.2f} {lab_final['seconds']:15.2f}")
    print(f"{'lab scheme within 5 s: RMSE ° / jump °':42s} {'':>10s} {lab_5s['rmse']:7.3f} / {lab_5s['jump']:.3f}")
    print(
        f"{'distance, % of expert':42s} {walks['lesson'].distance / walk_expert.distance:10.1%} "
        f"{walks['lab'].distance / walk_expert.distance:15.1%}"
    )
    headline = {
        "lesson_heldout_rmse_deg": round(lesson_pick["rmse"], 4),
        "lesson_wrap_jump_deg": round(lesson_pick["jump"], 4),
        "lesson_train_s": round(lesson_pick["seconds"], 3),
        "lesson_epochs": lesson_pick["epochs"],
        "lesson_meets_goal_within_5s": bool(
            lesson_pick["seconds"] <= args.target_seconds
            and lesson_pick["rmse"] <= args.target_rmse_deg
            and lesson_pick["jump"] <= args.target_jump_deg
        ),
        "lesson_seconds_to_goal": round(lesson_goal["seconds"], 3) if lesson_goal else None,
        "lab_seconds_to_goal": (
            round(first_at_goal(rows, "lab", args)["seconds"], 3) if first_at_goal(rows, "lab", args) else None
        ),
        "lab_heldout_rmse_deg": round(lab_final["rmse"], 4),
        "lab_wrap_jump_deg": round(lab_final["jump"], 4),
        "lab_train_s": round(lab_final["seconds"], 3),
        "lab_epochs": lab_final["epochs"],
        "lab_5s_heldout_rmse_deg": round(lab_5s["rmse"], 4),
        "lab_5s_wrap_jump_deg": round(lab_5s["jump"], 4),
        "expert_distance_m": round(walk_expert.distance, 4),
        "lesson_distance_ratio": round(walks["lesson"].distance / walk_expert.distance, 4),
        "lesson_fell": walks["lesson"].fell,
        "lab_distance_ratio": round(walks["lab"].distance / walk_expert.distance, 4),
        "lab_fell": walks["lab"].fell,
        "sim_x_real_time": round(walk_expert.sim_seconds_per_second, 1),
        "render_ms_per_frame": round(render_ms, 2),
        "encode_ms_per_frame": round(encode_ms, 2),
        "load_average": round(load, 2),
    }
    print(json.dumps(headline))
    return headline


if __name__ == "__main__":
    main()
