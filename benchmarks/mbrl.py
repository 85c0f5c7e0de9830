"""Lesson 04 benchmark: MBRL steps/seconds to −200 on Pendulum-v1, BC vs DAgger labels, planner vs policy speed.

Runs the *solution notebook's* own functions (its exercise and definition cells are executed here, so
there is one implementation of the algorithms, not two) with seeds, on one torch thread:

1. ``mbrl_loop`` with random shooting and with CEM (learned model, MPC): real environment steps and
   training wall seconds (evaluation excluded) until the mean return over 10 evaluation episodes from
   random starts first reaches −200. Baseline (quoted from the issue, not run here: Stable-Baselines3
   is not installed): SAC with the RL Zoo's Pendulum settings, first −200 after about 4 000 steps and a
   minute of wall time.
2. BC (full expert episodes) vs DAgger (rounds of 2×50-step rollouts): expert labels until the
   seed-mean normalised return reaches 0.9, the expert being CEM with the true dynamics.
3. One action of that planner vs one action of the distilled policy (exported to NumPy, and as a torch module).

    python benchmarks/mbrl.py [--seeds 3] [--quick]

Prints a table (figure and baseline side by side); the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import time
from pathlib import Path

import nbformat
import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "solutions" / "04_mbrl_dagger.ipynb"
PRELUDE = (
    "import time\nfrom dataclasses import dataclass\nimport numpy as np\nimport torch\nfrom torch import nn\n"
    "from labkit import mbrl\nfrom labkit.mbrl import plots as mbrl_plots\nfrom labkit.mbrl.experts import LQRExpert\n"
    "LOW, HIGH = mbrl.action_bounds(mbrl.PENDULUM)\n"
)


def _definitions_only(source: str) -> bool:
    """True for a cell of function/class definitions and constant assignments (no experiment runs)."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return False

    def constant(node):
        if isinstance(node, ast.Call):  # dict(...) of literals, e.g. RS_PLANNER = dict(horizon=15, ...)
            return (
                isinstance(node.func, ast.Name)
                and node.func.id == "dict"
                and all(constant(k.value) for k in node.keywords)
            )
        try:
            ast.literal_eval(node)
            return True
        except ValueError:
            return (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == "action_bounds"
            )

    return bool(tree.body) and all(
        isinstance(s, (ast.FunctionDef, ast.ClassDef, ast.Import, ast.ImportFrom))
        or (isinstance(s, ast.Assign) and constant(s.value))
        for s in tree.body
    )


def load_solution() -> dict:
    """The solution notebook's definitions (exercises + provided code) in a fresh namespace."""
    ns: dict = {}
    exec(PRELUDE, ns)
    nb = nbformat.read(str(NOTEBOOK), as_version=4)
    for cell in nb.cells:
        if (
            cell.cell_type == "code"
            and "parameters" not in cell.metadata.get("tags", [])
            and "labkit.setup" not in cell.source
            and _definitions_only(cell.source)
        ):
            exec(compile(cell.source, f"{NOTEBOOK.name}", "exec"), ns)
    return ns


def mbrl_figures(ns: dict, seeds: int, eval_at: tuple) -> dict:
    """Steps and training seconds to −200 per planner and seed."""
    out = {}
    for name, planner in [("random shooting", ns["random_shooting"]), ("CEM", ns["cem"])]:
        kwargs = ns["RS_PLANNER"] if name == "random shooting" else ns["CEM_PLANNER"]
        rows = []
        for seed in range(seeds):
            gen = torch.Generator().manual_seed(seed)

            def plan(obs, dyn, p=planner, g=gen, k=kwargs):
                return p(obs, dyn, ns["mbrl"].pendulum_reward, low=ns["LOW"], high=ns["HIGH"], generator=g, **k)

            start = time.perf_counter()
            run = ns["mbrl_loop"](plan, ns["MBRLConfig"](n_steps=max(eval_at)), seed=seed, eval_at=eval_at, n_eval=10)
            hit = next(((n, t) for n, R, t in run["curve"] if R.mean() >= -200), None)
            rows.append(
                {
                    "seed": seed,
                    "steps": hit[0] if hit else None,
                    "seconds": hit[1] if hit else None,
                    "final": float(run["curve"][-1][1].mean()),
                    "wall_with_eval": time.perf_counter() - start,
                }
            )
            print(
                f"  {name:16s} seed {seed}: steps to -200 {rows[-1]['steps']}, training s "
                f"{rows[-1]['seconds'] and round(rows[-1]['seconds'], 1)}, final {rows[-1]['final']:.0f}",
                flush=True,
            )
        out[name] = rows
    return out


def imitation_figures(ns: dict, seeds: int, bc_demos: tuple, rounds: int, fit_steps: int) -> dict:
    """Labels BC and DAgger need to reach 90 % of the expert (seed-mean curves), and the distilled policy."""
    mbrl, expert = ns["mbrl"], ns["expert"]
    r_exp = mbrl.evaluate(expert, n_episodes=20).mean()
    r_rand = mbrl.evaluate(mbrl.random_policy(seed=0), n_episodes=20).mean()

    def norm(net):
        return mbrl.normalized_return(mbrl.evaluate(ns["as_policy"](net), n_episodes=20), r_exp, r_rand)

    bc, dg, labels, policy = [], [], None, None
    for seed in range(seeds):
        demos = mbrl.rollout(expert, mbrl.PENDULUM, n_episodes=max(bc_demos), seed=100 * seed + 50)
        row = []
        for k in bc_demos:
            torch.manual_seed(seed)
            net = ns["make_policy"]()
            ns["fit_policy"](
                net,
                demos.obs[:k].reshape(-1, 3),
                demos.actions[:k].reshape(-1, 1),
                int(1.5 * fit_steps),
                generator=torch.Generator().manual_seed(seed),
            )
            row.append(norm(net))
        bc.append(row)
        torch.manual_seed(seed)
        net, row = ns["make_policy"](), []
        labels = ns["dagger"](
            expert,
            net,
            mbrl.PENDULUM,
            rounds,
            2,
            50,
            2,
            fit_steps,
            seed=seed,
            on_round=lambda r, n, p, row=row: row.append(norm(p)),
        )["labels"]
        dg.append(row)
        policy = policy or net
        print(f"  seed {seed}: BC {np.round(bc[-1], 2).tolist()} | DAgger {np.round(dg[-1], 2).tolist()}", flush=True)

    def need(xs, curve):
        return next((n for n, v in zip(xs, np.mean(curve, 0)) if v >= 0.9), None)

    bc_labels = [200 * k for k in bc_demos]
    per_seed = [(need(bc_labels, [b]), need(labels, [d])) for b, d in zip(bc, dg)]
    return {
        "expert": float(r_exp),
        "random": float(r_rand),
        "bc_labels": need(bc_labels, bc),
        "dagger_labels": need(labels, dg),
        "per_seed": per_seed,
        "policy": policy,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds per method")
    parser.add_argument("--quick", action="store_true", help="fewer evaluation points and imitation rounds")
    args = parser.parse_args()
    torch.set_num_threads(1)
    load = os.getloadavg()[0]
    ns = load_solution()
    t0 = time.perf_counter()
    eval_at = (20, 50, 100, 200, 300) if args.quick else (20, 50, 100, 150, 200, 300, 500, 1000)
    print("MBRL on Pendulum-v1 (10 evaluation episodes per point)", flush=True)
    mb = mbrl_figures(ns, args.seeds, eval_at)
    print("BC vs DAgger (expert: CEM with the true dynamics; 20 evaluation episodes per point)", flush=True)
    im = imitation_figures(
        ns, args.seeds, (1, 2, 3, 4, 6, 8) if not args.quick else (1, 2, 4, 8), 8 if not args.quick else 5, 800
    )
    obs = ns["mbrl"].pendulum_obs([2.5], [0.3])[0]
    t_plan = ns["mbrl"].time_per_action(ns["expert"], obs, repeats=50)
    t_pol = ns["mbrl"].time_per_action(ns["mbrl"].numpy_policy(im["policy"]), obs, repeats=500)
    t_torch = ns["mbrl"].time_per_action(ns["as_policy"](im["policy"]), obs, repeats=500)

    def summary(rows, key):
        vals = [r[key] for r in rows]
        return (None, None) if any(v is None for v in vals) else (float(np.mean(vals)), float(np.max(vals)))

    print(
        f"\n| figure | this run ({args.seeds} seeds; load avg {load:.1f} on {os.cpu_count()} cores) "
        "| baseline / target |"
    )
    print("|---|---|---|")
    for name in ("random shooting", "CEM"):
        (s_mean, s_max), (t_mean, t_max) = summary(mb[name], "steps"), summary(mb[name], "seconds")

        def fmt(m, x, u):
            return "not reached by every seed" if m is None else f"mean {m:.0f}{u}, worst {x:.0f}{u}"

        print(f"| {name}: real steps to −200 | {fmt(s_mean, s_max, '')} | SAC ≈ 4 000; target ≤ 1 000 (CEM) |")
        print(f"| {name}: training seconds to −200 | {fmt(t_mean, t_max, ' s')} | SAC ≈ 60 s; target ≤ 30 s (CEM) |")
    ratio = im["bc_labels"] / im["dagger_labels"] if im["bc_labels"] and im["dagger_labels"] else None
    print(f"| expert labels to 90 % of the expert: BC | {im['bc_labels'] or 'not reached'} | — |")
    print(f"| expert labels to 90 % of the expert: DAgger | {im['dagger_labels'] or 'not reached'} | ≤ BC / 3 |")
    print(f"| BC / DAgger labels (per seed) | {ratio and round(ratio, 2)} ({im['per_seed']}) | ≥ 3 |")
    print(
        f"| one action: planner vs distilled policy (NumPy) | {t_plan * 1e3:.2f} ms vs {t_pol * 1e6:.0f} µs = "
        f"{t_plan / t_pol:.0f}× | ≥ 100× |"
    )
    print(
        f"| one action: planner vs distilled policy (torch module) | {t_plan * 1e3:.2f} ms vs {t_torch * 1e6:.0f} µs = "
        f"{t_plan / t_torch:.0f}× | — |"
    )
    print(f"| expert / random return | {im['expert']:.0f} / {im['random']:.0f} | — |")
    print(f"benchmark wall time {time.perf_counter() - t0:.0f} s")
    cem_steps, cem_secs = summary(mb["CEM"], "steps"), summary(mb["CEM"], "seconds")
    rs_steps, rs_secs = summary(mb["random shooting"], "steps"), summary(mb["random shooting"], "seconds")
    print(
        json.dumps(
            {
                "seeds": args.seeds,
                "load_avg": round(load, 2),
                "cem_steps_to_-200_mean": cem_steps[0],
                "cem_steps_to_-200_worst": cem_steps[1],
                "cem_seconds_to_-200_mean": cem_secs[0],
                "cem_seconds_to_-200_worst": cem_secs[1],
                "rs_steps_to_-200_mean": rs_steps[0],
                "rs_steps_to_-200_worst": rs_steps[1],
                "rs_seconds_to_-200_mean": rs_secs[0],
                "rs_seconds_to_-200_worst": rs_secs[1],
                "bc_labels_to_90pct": im["bc_labels"],
                "dagger_labels_to_90pct": im["dagger_labels"],
                "bc_over_dagger_labels": ratio,
                "planner_ms_per_action": t_plan * 1e3,
                "policy_us_per_action": t_pol * 1e6,
                "policy_speedup": t_plan / t_pol,
                "torch_policy_us_per_action": t_torch * 1e6,
                "torch_policy_speedup": t_plan / t_torch,
                "sac_reference_steps": 4000,
                "sac_reference_seconds": 60,
            }
        )
    )


if __name__ == "__main__":
    main()
