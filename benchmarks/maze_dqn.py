"""Lesson 03 benchmark: time to solve the report's mazes, the lesson's DQN against the report's scheme.

"Solved" = the greedy policy wins from every free cell (the completion check). Both schemes stop at
their first passing check, and the time includes the checks; afterwards every solved run is replayed
the way the grader does it (full MazeEnv games, greedy from each free cell, until a win or a loss).
  - lesson: `train_dqn` with the default `DQNConfig`, taken from solutions/03_maze_dqn.ipynb (the
    notebook's own exercise code, not a copy): 32 rats in MazeVectorEnv, one replay memory, 2
    gradient steps of 256 transitions per env step, a target network synced every 10 steps;
  - report: Zafrany's qtrain as used in the Unicamp report, in PyTorch: one rat, after every move
    sample 32 transitions from a memory of 8 x cells and fit 8 epochs in batches of 16 (16 Adam steps)
    on targets from the same network (no target network), the raw observation into
    Dense(cells)-PReLU-Dense(cells)-PReLU-Dense(4), ε 0.1 -> 0.05 once the win rate over the last
    cells/2 games passes 0.9, stop when those games were all won and the completion check passes.
Median and range over seeds for 7x7 and 10x10, in the same run; then the lesson's scheme, unchanged,
on random mazes up to 10x10. Goals: <= 3 s median on 7x7 and <= 15 s on 10x10 on 2 cores, >= 15x
faster than the report's scheme.

    python benchmarks/maze_dqn.py [--seeds 5] [--report-cap 300] [--unseen 5]
Last line: one JSON object with the headline figures.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import random
import sys
import time
import types
from collections import deque
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from labkit import contract
from labkit.maze import MAZES, MazeEnv, random_maze

GOAL_SECONDS = {"7x7": 3.0, "10x10": 15.0}
GOAL_SPEEDUP = 15.0


def load_solution(path=REPO / "solutions" / "03_maze_dqn.ipynb") -> dict:
    """The solution notebook's imports and top-level classes/functions (no experiment code runs)."""
    nb = contract.read(path)
    module = types.ModuleType("lesson03_solution")  # dataclasses look their module up in sys.modules
    sys.modules[module.__name__] = module
    ns = module.__dict__
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        keep = (ast.Import, ast.ImportFrom) if i == contract.setup_index(nb) else (ast.FunctionDef, ast.ClassDef)
        body = [node for node in ast.parse(cell.source).body if isinstance(node, keep)]
        exec(compile(ast.Module(body=body, type_ignores=[]), f"<cell {i}>", "exec"), ns)
    return ns


def grader_style_wins(q_net, maze) -> bool:
    """Full MazeEnv games, greedy from every free cell, until a win or a loss (as the grader plays)."""
    env = MazeEnv(maze)
    with torch.no_grad():
        q = q_net(torch.as_tensor(np.stack([env.observation_of(c) for c in env.free_cells]))).numpy()
    index = {cell: i for i, cell in enumerate(env.free_cells)}
    for cell in env.free_cells:
        env.reset(options={"start": cell})
        terminated, info = False, {}
        while not terminated:
            _, _, terminated, _, info = env.step(int(np.argmax(q[index[env.agent]])))
        if info["status"] != "win":
            return False
    return True


def report_network(n_cells: int) -> torch.nn.Module:
    """Keras' Dense(cells) PReLU Dense(cells) PReLU Dense(4): glorot-uniform weights, zero biases,
    PReLU slopes per unit starting at 0 (Keras' defaults)."""
    net = torch.nn.Sequential(
        torch.nn.Linear(n_cells, n_cells),
        torch.nn.PReLU(n_cells, init=0.0),
        torch.nn.Linear(n_cells, n_cells),
        torch.nn.PReLU(n_cells, init=0.0),
        torch.nn.Linear(n_cells, 4),
    )
    for m in net:
        if isinstance(m, torch.nn.Linear):
            torch.nn.init.xavier_uniform_(m.weight)
            torch.nn.init.zeros_(m.bias)
    return net


def train_report_scheme(maze, seed, greedy_wins, cap_s, gamma=0.95, data_size=32):
    """Zafrany's qtrain (one rat, no target network, 8 epochs x batch 16 after every move) in PyTorch;
    targets are predicted in one batch per step (the original called predict twice per transition)."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    start = time.perf_counter()
    env = MazeEnv(maze)
    n = env.grid.size
    net = report_network(n)
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3, fused=True)  # the same Adam kernel as the lesson's
    memory: deque = deque(maxlen=8 * n)
    epsilon, window, history, steps = 0.1, n // 2, [], 0
    while time.perf_counter() - start < cap_s:
        obs, _ = env.reset(options={"start": random.choice(env.free_cells)})
        game_over = False
        while not game_over:
            if np.random.rand() < epsilon:
                action = random.choice(env.valid_actions())
            else:
                with torch.no_grad():
                    action = int(net(torch.as_tensor(obs)[None]).argmax())
            next_obs, reward, game_over, _, info = env.step(action)
            memory.append((obs, action, reward, next_obs, game_over))
            obs, steps = next_obs, steps + 1
            rows = np.random.choice(len(memory), min(len(memory), data_size), replace=False)
            s = torch.as_tensor(np.stack([memory[j][0] for j in rows]))
            s2 = torch.as_tensor(np.stack([memory[j][3] for j in rows]))
            a = torch.as_tensor([memory[j][1] for j in rows])
            r = torch.as_tensor([memory[j][2] for j in rows], dtype=torch.float32)
            done = torch.as_tensor([memory[j][4] for j in rows], dtype=torch.float32)
            with torch.no_grad():
                targets = net(s)
                targets[torch.arange(len(rows)), a] = r + gamma * (1 - done) * net(s2).max(dim=1).values
            for _ in range(8):  # model.fit(epochs=8, batch_size=16)
                order = torch.randperm(len(rows))
                for b in range(0, len(rows), 16):
                    batch = order[b : b + 16]
                    loss = torch.nn.functional.mse_loss(net(s[batch]), targets[batch])
                    optimizer.zero_grad()
                    loss.backward()
                    optimizer.step()
        history.append(info["status"] == "win")
        win_rate = sum(history[-window:]) / window if len(history) > window else 0.0
        if win_rate > 0.9:
            epsilon = 0.05
        if sum(history[-window:]) == window and greedy_wins(net, maze).all():
            return net, {"solved": True, "seconds": time.perf_counter() - start, "steps": steps, "games": len(history)}
    return net, {"solved": False, "seconds": time.perf_counter() - start, "steps": steps, "games": len(history)}


def summary(runs, cap=None):
    """Median and range of wall and CPU seconds; an unsolved run counts as its cap (a lower bound)."""
    secs = [r["seconds"] if r["solved"] else max(r["seconds"], cap or float("inf")) for r in runs]
    cpu = [r["cpu_seconds"] if r["solved"] else float("inf") for r in runs]
    return {
        "solved": sum(r["solved"] for r in runs),
        "runs": len(runs),
        "median_s": float(np.median(secs)),
        "range_s": [float(min(secs)), float(max(secs))],
        "median_cpu_s": float(np.median(cpu)),
        "all_verified": all(r.get("verified") for r in runs),
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5, help="training seeds per maze and scheme")
    p.add_argument("--report-cap", type=float, default=300.0, help="seconds before a report-scheme run gives up")
    p.add_argument("--unseen", type=int, default=5, help="random mazes (5x5 .. 10x10) for the lesson's scheme")
    p.add_argument("--threads", type=int, default=1, help="torch threads (tiny nets: 1 is fastest)")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    sol = load_solution()
    train_dqn, config, greedy_wins = sol["train_dqn"], sol["DQNConfig"](), sol["greedy_wins"]
    load_before = os.getloadavg()
    train_dqn(MAZES["7x7"], sol["DQNConfig"](max_updates=20), seed=0)  # warm-up: one-time imports
    train_report_scheme(MAZES["7x7"], 0, greedy_wins, cap_s=0.5)

    # The two schemes alternate seed by seed, so a change in the machine's load hits both alike.
    results = {(name, scheme): [] for name in MAZES for scheme in ("lesson", "report")}
    for name, maze in MAZES.items():
        for seed in tqdm(range(args.seeds), desc=f"maze {name}", leave=False):
            for scheme in ("lesson", "report"):
                t0, c0 = time.perf_counter(), time.process_time()
                if scheme == "lesson":
                    net, h = train_dqn(maze, config, seed=seed)
                    run = {"solved": h["solved"], "updates": h["updates"]}
                else:
                    net, run = train_report_scheme(maze, seed, greedy_wins, args.report_cap)
                run.update(seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0)
                run["verified"] = run["solved"] and grader_style_wins(net, maze)
                results[(name, scheme)].append(run)

    unseen = []
    shapes = [(5, 5), (6, 8), (8, 8), (7, 10), (10, 10), (9, 9), (10, 8)][: args.unseen]
    for i, shape in enumerate(tqdm(shapes, desc="unseen mazes", leave=False)):
        maze = random_maze(*shape, seed=1000 + i)
        t0 = time.perf_counter()
        net, h = train_dqn(maze, config, seed=0)
        unseen.append(
            {
                "maze": f"{shape[0]}x{shape[1]}",
                "solved": h["solved"],
                "seconds": time.perf_counter() - t0,
                "updates": h["updates"],
                "verified": h["solved"] and grader_style_wins(net, maze),
            }
        )
    load_after = os.getloadavg()

    print(
        f"\nLesson 03 benchmark — time to solve (greedy win from every free cell), {args.seeds} seeds, "
        f"{args.threads} torch thread(s), {os.cpu_count()} CPUs, load average {load_before[0]:.1f} -> "
        f"{load_after[0]:.1f}"
    )
    print(
        f"{'maze':<7}{'scheme':<9}{'solved':>8}{'median s':>10}{'range s':>16}{'cpu s':>8}"
        f"{'work (median)':>22}{'goal':>10}"
    )
    headline = {}
    for name in MAZES:
        lesson, report = summary(results[(name, "lesson")]), summary(results[(name, "report")], args.report_cap)
        speedup = report["median_s"] / lesson["median_s"]
        cpu_speedup = report["median_cpu_s"] / lesson["median_cpu_s"]
        capped = report["solved"] < report["runs"]
        for scheme, s in (("lesson", lesson), ("report", report)):
            runs = results[(name, scheme)]
            work = (
                f"{int(np.median([r['updates'] for r in runs]))} updates"
                if scheme == "lesson"
                else f"{int(np.median([r['steps'] for r in runs]))} moves x 16"
            )
            goal = f"<= {GOAL_SECONDS[name]:g} s" if scheme == "lesson" else ""
            lo, hi = s["range_s"]
            mark = ">" if scheme == "report" and capped else ""
            cpu = f"{s['median_cpu_s']:.2f}" if np.isfinite(s["median_cpu_s"]) else "-"
            print(
                f"{name:<7}{scheme:<9}{s['solved']:>5}/{s['runs']:<2}{s['median_s']:>10.2f}"
                f"{f'{lo:.2f} - {mark}{hi:.2f}':>16}{cpu:>8}{work:>22}{goal:>10}"
            )
        print(
            f"{'':<7}speedup {'>=' if capped else ''}{speedup:.1f}x wall (median / median; goal >= {GOAL_SPEEDUP:g}x)"
            + (f", {cpu_speedup:.1f}x CPU time" if np.isfinite(cpu_speedup) else "")
        )
        headline[f"maze_{name}"] = {
            "lesson_median_s": round(lesson["median_s"], 3),
            "lesson_range_s": [round(v, 3) for v in lesson["range_s"]],
            "lesson_solved": f"{lesson['solved']}/{lesson['runs']}",
            "report_median_s": round(report["median_s"], 3),
            "report_range_s": [round(v, 3) for v in report["range_s"]],
            "report_solved": f"{report['solved']}/{report['runs']}",
            "report_capped": capped,
            "speedup": round(speedup, 1),
            "cpu_speedup": round(cpu_speedup, 1) if np.isfinite(cpu_speedup) else None,
            "verified_like_grader": lesson["all_verified"],
            "goal_seconds_met": lesson["median_s"] <= GOAL_SECONDS[name],
            "goal_speedup_met": speedup >= GOAL_SPEEDUP,
        }
    print("unseen random mazes, lesson scheme (same DQNConfig):")
    for u in unseen:
        print(
            f"  {u['maze']:>6}: {'solved' if u['solved'] else 'NOT solved'} in {u['seconds']:.2f} s "
            f"({u['updates']} updates){'' if u['verified'] or not u['solved'] else ' — grader replay disagrees!'}"
        )
    headline["unseen"] = {
        "solved": f"{sum(u['verified'] for u in unseen)}/{len(unseen)}",
        "median_s": round(float(np.median([u["seconds"] for u in unseen])), 3) if unseen else None,
    }
    headline["machine"] = {
        "cpus": os.cpu_count(),
        "threads": args.threads,
        "load_avg_before": round(load_before[0], 2),
        "load_avg_after": round(load_after[0], 2),
    }
    print(json.dumps(headline))
    return headline


if __name__ == "__main__":
    main()
