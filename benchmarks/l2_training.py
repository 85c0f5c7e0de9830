"""Benchmark of lesson 01's training: six (dataset, λ) models, 5 000 epochs × 4 mini-batches of 50.

Baseline: the plain way — six nn.Sequential models trained one after another, torch.optim.Adam
defaults (measured on BASELINE_EPOCHS epochs and projected linearly to the full budget).
Lesson: the six models stacked in one StackedMLP, one fused Adam, one torch thread (full budget).
Also: the stacked run with two threads, and the agreement of the stacked models with the baseline ones.
Last line: one JSON object with the headline figures.
"""

import json
import os
import sys
import time

import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from labkit import l2reg

EPOCHS = int(os.environ.get("EPOCHS", 5000))
BASELINE_EPOCHS = int(os.environ.get("BASELINE_EPOCHS", 500))


def penalty(params, lam, m):  # J_L2 per model (kept here: labkit ships no solutions)
    squares = sum(p.pow(2).flatten(1).sum(dim=1) for p in params)
    return torch.as_tensor(lam, dtype=squares.dtype) * squares / (2 * m)


def stacked(cfg, epochs, threads):
    torch.set_num_threads(threads)
    datasets = l2reg.make_datasets(cfg)
    stack = l2reg.stack_models(datasets, cfg.lams)
    model = l2reg.StackedMLP(seeds=[d for d in range(2) for _ in cfg.lams], hidden=cfg.hidden)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, fused=True)
    gen = torch.Generator().manual_seed(cfg.shuffle_seed)
    t, c = time.perf_counter(), time.process_time()
    for _ in range(epochs):
        for xb, yb in l2reg.minibatches(stack.x, stack.y, cfg.batch_size, gen):
            cost = F.binary_cross_entropy_with_logits(model(xb), yb, reduction="none").mean(1) + penalty(
                model.weights, stack.lam, stack.x.shape[1]
            )
            opt.zero_grad()
            cost.sum().backward()
            opt.step()
    return time.perf_counter() - t, time.process_time() - c, model


def baseline(cfg, epochs):
    torch.set_num_threads(1)
    datasets = l2reg.make_datasets(cfg)
    stack = l2reg.stack_models(datasets, cfg.lams)
    init = l2reg.StackedMLP(seeds=[d for d in range(2) for _ in cfg.lams], hidden=cfg.hidden)
    nets = [init.to_sequential(k) for k in range(len(stack.kinds))]
    t, c = time.perf_counter(), time.process_time()
    for k, net in enumerate(nets):
        opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
        gen = torch.Generator().manual_seed(cfg.shuffle_seed)
        for _ in range(epochs):
            for xb, yb in l2reg.minibatches(stack.x[k : k + 1], stack.y[k : k + 1], cfg.batch_size, gen):
                loss = F.binary_cross_entropy_with_logits(net(xb[0]).squeeze(-1), yb[0])
                loss = loss + float(stack.lam[k]) / (2 * stack.x.shape[1]) * sum(
                    net[i].weight.pow(2).sum() for i in (0, 2)
                )
                opt.zero_grad()
                loss.backward()
                opt.step()
    return time.perf_counter() - t, time.process_time() - c, nets


def main():
    cfg = l2reg.L2Config(data_seed=5)

    def steps(e):
        return e * -(-cfg.n_train // cfg.batch_size)

    load = os.getloadavg()[0]
    b_wall, b_cpu, nets = baseline(cfg, BASELINE_EPOCHS)
    s_small = stacked(cfg, BASELINE_EPOCHS, 1)
    agree = max(
        float((s_small[2].to_sequential(k)[0].weight - net[0].weight).abs().max().detach())
        for k, net in enumerate(nets)
    )
    s1_wall, s1_cpu, _ = stacked(cfg, EPOCHS, 1)
    s2_wall, s2_cpu, _ = stacked(cfg, min(EPOCHS, BASELINE_EPOCHS), 2)
    scale = EPOCHS / BASELINE_EPOCHS
    rows = [
        (
            "6 × nn.Sequential, Adam, one after another (baseline)",
            b_wall * scale,
            b_cpu * scale,
            1e6 * b_cpu / steps(BASELINE_EPOCHS),
            f"projected from {BASELINE_EPOCHS} epochs",
        ),
        ("StackedMLP (K=6), fused Adam, 1 thread (lesson)", s1_wall, s1_cpu, 1e6 * s1_cpu / steps(EPOCHS), "measured"),
        (
            "StackedMLP (K=6), fused Adam, 2 threads",
            s2_wall * EPOCHS / min(EPOCHS, BASELINE_EPOCHS),
            s2_cpu * EPOCHS / min(EPOCHS, BASELINE_EPOCHS),
            1e6 * s2_cpu / steps(min(EPOCHS, BASELINE_EPOCHS)),
            f"projected from {min(EPOCHS, BASELINE_EPOCHS)} epochs",
        ),
    ]
    print(
        f"training budget: {EPOCHS} epochs × {steps(1)} mini-batches, 6 models; load average at start {load:.1f} "
        f"on {os.cpu_count()} cores"
    )
    print(f"{'variant':58s} {'wall s':>8s} {'CPU s':>8s} {'CPU µs/step':>12s}  note")
    for name, wall, cpu, per_step, note in rows:
        print(f"{name:58s} {wall:8.1f} {cpu:8.1f} {per_step:12.0f}  {note}")
    print(f"stacked vs baseline after {BASELINE_EPOCHS} epochs: max |ΔW1| = {agree:.1e}")
    print(
        json.dumps(
            {
                "baseline_wall_s": round(b_wall * scale, 1),
                "lesson_wall_s": round(s1_wall, 1),
                "lesson_cpu_s": round(s1_cpu, 1),
                "speedup_cpu": round(b_cpu * scale / s1_cpu, 1),
                "two_threads_wall_s": round(rows[2][1], 1),
                "max_abs_diff_vs_baseline": agree,
                "load_average": round(load, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
