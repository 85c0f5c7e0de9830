"""Lesson 02 benchmark: survival under 20 random pushes against the number of expert labels.

Walkers (every one walked under the same 20 test pushes, up to 10 N for 0.1 s, drawn from a seed
that no training walk uses):
  - time-indexed: the expert's gait cycle replayed by phase (open loop; the lab's 125 labels);
  - BC, clean:    a clone of the stabilised expert from n clean expert walks (the expert executes its
                  targets plus N(0, noise²), so the walks differ; labels are its noise-free targets);
  - BC, pushed:   a clone from n expert walks, each pushed once by a training push;
  - DAgger:       round 0 = one clean expert walk, then each round the *learner* alone walks
                  `dagger_walks` training pushes, every state it visits is labelled by the stabilised
                  expert, aggregated with all earlier rounds, and the clone is refit from scratch;
  - stabilised expert: the labeller itself.
The clone: phase features (3 harmonics) + scaled torso attitude and rates -> the lab's network,
normalised targets, full-batch Adam with a cosine schedule (lesson 02's recipe).

    python benchmarks/push_survival.py [--seeds 0 1 2] [--test-pushes 40] [--noise 0.002]
Last line: one JSON object with every curve.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
import torch

from labkit.humanoid import Simulator
from labkit.humanoid.pushes import (
    PushConfig,
    _default_expert,
    demonstrations,
    expert_labels,
    push_set,
    survival_table,
    time_indexed,
    walk,
)

HARMONICS, ATTITUDE_SCALE = 3, torch.tensor([10.0, 10.0, 1.0, 1.0])


def features(obs) -> torch.Tensor:
    obs = torch.as_tensor(np.asarray(obs), dtype=torch.float32).reshape(-1, 5)
    angle = 2 * math.pi * obs[:, :1] * torch.arange(1, HARMONICS + 1)
    return torch.cat([torch.sin(angle), torch.cos(angle), obs[:, 1:] * ATTITUDE_SCALE], dim=1)


def clone(obs, labels, epochs: int, seed: int):
    torch.manual_seed(seed)
    y = torch.as_tensor(labels, dtype=torch.float32)
    mean, std = y.mean(0), y.std(0).clamp_min(1e-3)
    net = torch.nn.Sequential(
        torch.nn.Linear(2 * HARMONICS + 4, 75),
        torch.nn.LeakyReLU(0.01),
        torch.nn.Linear(75, 50),
        torch.nn.LeakyReLU(0.01),
        torch.nn.Linear(50, 20),
    )
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs, eta_min=1e-5)
    x, target = features(obs), (y - mean) / std
    for _ in range(epochs):
        opt.zero_grad()
        torch.mean((net(x) - target) ** 2).backward()
        opt.step()
        sched.step()

    def policy(o):
        with torch.no_grad():
            return (net(features(o)) * std + mean)[0].double().numpy()

    return policy


def curves_for(seed: int, args, sim) -> dict:
    """Every walker's (labels, policy) points for one seed (training pushes from seed + 1000)."""
    stab, config = _default_expert(), PushConfig()
    train = push_set(1000 + seed, config, n=64)  # [:32] demonstrations, [32:] DAgger's walks
    curves = {
        "time-indexed": [(125, time_indexed(stab))],
        "stabilised expert": [(0, None)],
        "BC, clean demos": [],
        "BC, pushed demos": [],
        "DAgger": [],
    }
    for n in args.bc_walks:
        _, o, a = demonstrations(n, None, stab, sim, config, noise=args.noise, seed=seed)
        curves["BC, clean demos"].append((len(o), clone(o, a, args.epochs, seed)))
        _, o, a = demonstrations(n, train[:32], stab, sim, config)  # the first n the expert survives
        curves["BC, pushed demos"].append((len(o), clone(o, a, args.epochs, seed)))
    _, o, a = demonstrations(1, None, stab, sim, config, noise=args.noise, seed=seed)  # round 0: a clean walk
    obs, labels = [o], [a]
    policy = clone(o, a, args.epochs, seed)
    curves["DAgger"].append((len(o), policy))
    for r in range(args.dagger_rounds):
        for p in train[32 + r * args.dagger_walks : 32 + (r + 1) * args.dagger_walks]:
            w = walk(policy, p, stab, sim, config)  # the learner alone acts
            obs.append(w.obs)
            labels.append(expert_labels(w.steps, w.obs, stab))  # the expert labels its states
        policy = clone(np.concatenate(obs), np.concatenate(labels), args.epochs, seed)
        curves["DAgger"].append((sum(len(v) for v in obs), policy))
    return curves


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--bc-walks", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--dagger-rounds", type=int, default=4)
    ap.add_argument("--dagger-walks", type=int, default=2)
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--test-seed", type=int, default=7)
    ap.add_argument("--test-pushes", type=int, default=40)
    ap.add_argument("--noise", type=float, default=0.002, help="the clean demonstrations' execution noise (rad)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    stab = _default_expert()
    sim = Simulator(stab.expert.robot)
    test = push_set(args.test_seed, n=args.test_pushes)
    out, start = {}, time.perf_counter()
    for seed in args.seeds:
        t0 = time.perf_counter()
        curves = curves_for(seed, args, sim)
        t_train = time.perf_counter() - t0
        table = survival_table(curves, test, stab, sim)
        out[seed] = {"table": table, "train_s": round(t_train, 1), "total_s": round(time.perf_counter() - t0, 1)}
        print(f"seed {seed}: data + training {t_train:.0f} s, total {out[seed]['total_s']:.0f} s")
        for name, points in table.items():
            print(f"  {name:18s} " + "  ".join(f"{n:>5d}: {s:4.0%}" for n, s in points))
    print(f"{len(test)} test pushes (seed {args.test_seed}), {time.perf_counter() - start:.0f} s in all")
    for name in out[args.seeds[0]]["table"]:
        rates = np.array([[s for _, s in out[seed]["table"][name]] for seed in args.seeds])
        labels = np.array([[n for n, _ in out[seed]["table"][name]] for seed in args.seeds]).mean(0)
        se = rates.std(0, ddof=1) / np.sqrt(len(args.seeds)) if len(args.seeds) > 1 else 0 * rates[0]
        print(
            f"  {name:18s} "
            + "  ".join(f"{n:>6.0f}: {m:4.0%} ± {e:3.0%}" for n, m, e in zip(labels, rates.mean(0), se))
        )
    print(json.dumps({"seeds": out, "args": vars(args)}))


if __name__ == "__main__":
    main()
