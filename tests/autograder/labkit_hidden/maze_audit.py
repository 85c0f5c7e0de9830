"""The judge side of :class:`labkit.maze.watch.TrainingWatch`: which of the card's loop steps (lesson 03, q6
``train_dqn``) a watched run's facts contradict, each as a message that names the run's numbers.

It reads only the watch's facts, the returned history (summarised in the kernel by
:func:`labkit.maze.watch.history_summary`) and the run's settings: it re-runs nothing and holds no exercise's
solution. The grader's q6 judge turns the problems into checks (``table_checks(LOOP, problems)``); importing this
module imports the kit's evidence readers.
"""

from __future__ import annotations

from labkit.grader.authoring.compare import list_or, listing, number_or, value

LOOP = {
    "sync": ("the target network is a copy of q_net, refreshed every sync_every gradient steps", 2, True),
    "explore": ("each environment step takes epsilon_greedy's actions with ε = cfg.epsilon", 2, True),
    "final_obs": ("a rat whose game ended is remembered with info['final_obs'] as s'", 1, True),
    "updates": ("updates_per_step dqn_update calls per environment step, on cfg.batch_size samples", 1, True),
    "stop": ("a completion check every check_every steps; stop at the first solved one", 1, True),
    "memory": ("the memory holds cfg.memory_factor × n_cells transitions", 0.5, False),
    "history": (
        "history reports the updates, the solved flag and one row per check (games, wins, win_rate)",
        0.5,
        False,
    ),
    "network": ("q_net is QNetwork(n_cells, cfg.hidden, cfg.raw_input)", 0.5, False),
}


def loop_problems(f, h, cfg: dict, n_cells: int) -> dict:
    """{step of LOOP: what went wrong} for the steps that one run's watched facts ``f`` and history ``h`` contradict."""

    def num(key):
        return number_or(f, key)

    def lst(key):
        return list_or(f, key)

    U = num("updates")  # gradient steps
    C = cfg["sync_every"]
    E = cfg["check_every"]
    steps = num("steps")  # environment steps
    syncs = lst("syncs")
    per_step = sorted(lst("per_step"))
    gammas = lst("gammas")
    checks = sorted(set(lst("checks")) - {0})  # a check before training is harmless
    solved_at = value(f, "solved_at")
    n_syncs = num("n_syncs")
    copies = num("sync_equal")
    rows = value(h, "rows") if isinstance(value(h, "rows"), list) else None
    memory = [cfg["memory_factor"] * n_cells, n_cells]
    found = {
        "sync": (
            num("same_object")
            or U > C
            and (
                not syncs
                or syncs[0] > C
                or n_syncs < (U - 1) // C - 1
                or copies != n_syncs
                or any(b - a != C for a, b in zip(syncs, syncs[1:]))
            ),
            f"in {U} gradient steps your target network "
            + (f"was q_net itself in {num('same_object')} and " if num("same_object") else "")
            + f"changed {n_syncs} times ({copies} of them to a copy of q_net) "
            f"after steps {listing(syncs)}; expected a separate copy of q_net, refreshed every {C} steps (after "
            f"steps {listing(range(C, U, C))})",
        ),
        "explore": (
            (steps and not num("eps_calls"))
            or lst("epsilons") != [cfg["epsilon"]]
            or num("followed") != steps
            or num("eps_rows") != steps * cfg["n_rats"],
            f"in {steps} environment steps epsilon_greedy was called {num('eps_calls')} times (ε = "
            f"{listing(lst('epsilons'))}, {num('eps_rows')} rats in all) and {num('followed')} steps sent its "
            f"actions; expected one call per step with ε = {cfg['epsilon']} for all {cfg['n_rats']} rats",
        ),
        "final_obs": (
            not num("wins_stored") or num("wins_final") != num("wins_stored"),
            f"of the {num('wins_stored')} winning transitions you remembered, {num('wins_final')} have the "
            "rat on the cheese in s'; expected all (at least one): remember info['final_obs'] for a rat "
            "whose game ended",
        ),
        "updates": (
            # sample() gives min(batch_size, stored): a run solved within a few env steps never fills a batch
            # (benchmarks/seed_robustness.py: the reference failed this under 1 seed in 200 when it was batch_size)
            per_step != [cfg["updates_per_step"]]
            or num("batch_max") != min(cfg["batch_size"], steps * cfg["n_rats"])
            or gammas != [cfg["gamma"]],
            f"{U} dqn_update calls in {steps} environment steps ({listing(per_step)} between two steps), "
            f"batches of at most {num('batch_max')}, γ = {listing(gammas)}; expected {cfg['updates_per_step']} "
            f"per step on batches of {min(cfg['batch_size'], steps * cfg['n_rats'])} (cfg.batch_size, or fewer "
            f"while fewer are stored), γ = {cfg['gamma']}",
        ),
        "stop": (
            checks != list(range(E, U + 1, E)) or (solved_at is not None and U != solved_at),
            f"completion checks after gradient steps {listing(checks)}, first solved at {solved_at}, stopped "
            f"after {U}; expected a check every {E} steps and the stop at the first one that wins everywhere",
        ),
        "memory": (
            lst("capacities") != [memory],
            f"ReplayMemory built with (capacity, obs_size) "
            f"{lst('capacities')}; expected {memory} (memory_factor × n_cells)",
        ),
        "history": (
            not isinstance(h, dict)
            or value(h, "updates") != U
            or rows != checks
            or value(h, "solved") is not (solved_at is not None),
            f"history says updates = {value(h, 'updates')}, solved = {value(h, 'solved')}, rows at "
            f"{listing(rows or [])}; your loop made {U} updates, checks at {listing(checks)}",
        ),
    }
    problems = {step: message for step, (bad, message) in found.items() if bad}
    return problems if "history" in problems else {**problems, **history_counts(f, h, n_cells)}


def history_counts(f, h, n_cells: int) -> dict:
    """{"history": what is wrong} when the rows' games / wins are not the rats' finished games and wins at each
    check, or a win_rate is not the share won of the last n_cells // 2 finished games (0.0 while none has; within
    one game of it, as rats that finish at the same step may be counted in any order), else {}."""
    at = [a for c, a in zip(list_or(f, "checks"), list_or(f, "at_checks")) if c != 0]  # as the rows: no update-0 check
    games, wins, rates = (list_or(h, k) for k in ("games", "wins", "win_rate"))
    if games != [a[0] for a in at] or wins != [a[1] for a in at]:
        return {
            "history": f"history's rows say games = {listing(games)}, wins = {listing(wins)}; the rats had "
            f"finished {listing(a[0] for a in at)} games and won {listing(a[1] for a in at)} at those "
            "checks (count each env step's finished games before its updates)"
        }
    slack = 1 / max(1, n_cells // 2) + 1e-9
    bad = [
        i
        for i, (r, a) in enumerate(zip(rates, at))
        if r is None or not 0 <= r <= 1 or (a[0] == 0 and r != 0) or len(a) > 2 and abs(r - a[2]) > slack
    ]
    if not bad:
        return {}
    i = bad[0]  # the first wrong row
    return {
        "history": f"history's win_rate at the checks {listing(rates)}: row {i} (after {at[i][0]} finished games) is "
        f"{rates[i]}; the share won of the last {n_cells // 2} finished games (n_cells // 2) was "
        f"{at[i][2] if len(at[i]) > 2 else '?'}; it is 0.0 only while no game has finished"
    }


def network_problem(net, hidden: int, n_cells: int, raw_input: bool) -> str:
    """'' when the run's q_net (``net`` = [raw_input, [first parameter's shape]]) is QNetwork(n_cells, hidden,
    raw_input), else what differs."""
    raw, first = ((net if isinstance(net, list) else []) + [None, None])[:2]
    if raw is raw_input and first == [[hidden, n_cells]]:
        return ""
    return (
        f"your q_net has raw_input = {raw} and a first layer of shape {first}; expected {raw_input} and "
        f"[[{hidden}, {n_cells}]]"
    )


def ablation_problems(f, h, net, cfg: dict, n_cells: int) -> dict:
    """{step: what went wrong} of the ablations' run (``ablation_config``: use_target = use_replay = False,
    raw_input = True; one env step of rats far from the cheese, then a check): the target is q_net itself, the
    memory holds only the latest step's n_rats transitions, the input mode, and the history's counts at its check."""
    found = {
        "sync": (
            number_or(f, "same_object") != number_or(f, "updates", -1) or number_or(f, "n_syncs"),
            f"your target network was q_net itself in {number_or(f, 'same_object')} of "
            f"{number_or(f, 'updates')} gradient steps and changed {number_or(f, 'n_syncs')} times; expected "
            "q_net itself at every step (use_target = False)",
        ),
        "memory": (
            list_or(f, "capacities") != [[cfg["n_rats"], n_cells]],
            f"ReplayMemory built with (capacity, "
            f"obs_size) {list_or(f, 'capacities')}; expected {[[cfg['n_rats'], n_cells]]} (use_replay = "
            "False: the latest step's n_rats transitions)",
        ),
        "network": (True, network_problem(net, cfg["hidden"], n_cells, True)),
    }
    if number_or(f, "games", -1) == 0:  # no game finished before its one check
        found["history"] = (True, history_counts(f, h, n_cells).get("history"))
    return {step: message for step, (bad, message) in found.items() if bad and message}
