"""Watching a DQN training run on the maze (lesson 03, ``train_dqn``): which steps of the loop happened.

``with TrainingWatch(ns) as watch: train_dqn(...)`` wraps, in the notebook's globals ``ns``, what the loop looks
up (``dqn_update``, ``epsilon_greedy``, ``greedy_wins``, ``ReplayMemory``, ``MazeVectorEnv``) and records plain
facts in ``watch.f`` (counts and short lists, no tensors): every call goes through to the original unchanged and
the originals are put back after the block. It is domain instrumentation, not an exercise solution: what a card
says the loop does, made observable (the grader's q6 probe reads these facts). Imports nothing from the grader.
"""

from __future__ import annotations

FACTS = (
    "updates",
    "n_syncs",
    "sync_equal",
    "same_object",
    "batch_max",
    "eps_calls",
    "eps_rows",
    "steps",
    "followed",
    "wins_stored",
    "wins_final",
    "games",
    "won",
)


def _keep(values, v, cap, distinct=True):
    if len(values) < cap and not (distinct and v in values):
        values.append(v)


class TrainingWatch:
    """Facts ``f`` about one ``train_dqn`` run (keys :data:`FACTS`, all 0 at first, and lists):

    * ``updates`` (dqn_update calls), ``batch_max`` (largest batch), ``gammas`` (first distinct γ);
    * target copies, seen at each update as a change of the target's parameters since the previous one:
      ``n_syncs``, ``sync_equal`` (changes to a copy of q_net), ``syncs`` (the update counts they came after),
      ``same_object`` (updates whose target was q_net itself);
    * ``eps_calls``, ``eps_rows``, ``epsilons``; ``steps`` of the first MazeVectorEnv built (the rats),
      ``followed`` (steps that sent exactly epsilon_greedy's actions since the previous step), ``per_step``
      (distinct update counts between two steps, after the first update);
    * ``games`` and ``won`` (the rats' finished games so far, and of those won), ``checks`` (update counts at each
      greedy_wins call) and ``at_checks`` ([games, won, win rate of the last n_cells // 2 finished games (0.0 before
      any)] there), ``solved_at`` (the first all-True check);
    * ``capacities`` ([capacity, obs_size] of each ReplayMemory), ``wins_stored`` (remembered transitions with
      done and reward 1), ``wins_final`` (of those, s' shows the rat on the cheese: the last cell is 0.5)."""

    def __init__(self, ns):
        self.ns, self.saved = ns, {}
        self.f = dict.fromkeys(FACTS, 0)
        self.f.update(
            syncs=[], gammas=[], epsilons=[], capacities=[], checks=[], at_checks=[], per_step=[], solved_at=None
        )
        self.last, self.pending, self.mark, self.rats, self.recent = None, [], 0, None, []

    def __enter__(self):
        import numpy as np
        import torch

        f, spy, old = (
            self.f,
            self,
            {n: self.ns[n] for n in ("dqn_update", "epsilon_greedy", "greedy_wins", "ReplayMemory", "MazeVectorEnv")},
        )

        def dqn_update(q_net, target_net, optimizer, batch, gamma):
            t = [p.detach().clone() for p in target_net.parameters()]
            if target_net is q_net:
                f["same_object"] += 1
            elif spy.last is not None and (len(t) != len(spy.last) or not all(map(torch.equal, t, spy.last))):
                f["n_syncs"] += 1  # the target changed since the previous step: a copy of q_net?
                f["sync_equal"] += all(torch.equal(a, b.detach()) for a, b in zip(t, q_net.parameters()))
                _keep(f["syncs"], f["updates"], 400, distinct=False)
            spy.last, f["batch_max"] = t, max(f["batch_max"], int(len(batch[1])))
            _keep(f["gammas"], float(gamma), 5)
            f["updates"] += 1
            return old["dqn_update"](q_net, target_net, optimizer, batch, gamma)

        def epsilon_greedy(q_values, epsilon, action_mask, rng):
            actions = old["epsilon_greedy"](q_values, epsilon, action_mask, rng)
            f["eps_calls"], f["eps_rows"] = f["eps_calls"] + 1, f["eps_rows"] + int(len(actions))
            _keep(f["epsilons"], float(epsilon), 5)
            spy.pending.append(np.asarray(actions).reshape(-1).copy())  # one call per rat is fine too
            return actions

        def greedy_wins(q_net, maze):
            won = old["greedy_wins"](q_net, maze)
            _keep(f["checks"], f["updates"], 400, distinct=False)
            rate = float(np.mean(spy.recent)) if spy.recent else 0.0
            _keep(f["at_checks"], [f["games"], f["won"], rate], 400, distinct=False)
            if f["solved_at"] is None and bool(np.asarray(won).all()):
                f["solved_at"] = f["updates"]
            return won

        class ReplayMemory(old["ReplayMemory"]):
            def __init__(self, capacity, obs_size):
                f["capacities"].append([int(capacity), int(obs_size)])
                super().__init__(capacity, obs_size)

            def remember(self, obs, actions, rewards, next_obs, dones):
                r, d, nxt = (np.asarray(torch.as_tensor(x, dtype=torch.float64)) for x in (rewards, dones, next_obs))
                won = (d > 0) & (r == 1.0)  # a win: s' must show the rat on the cheese (the last cell)
                f["wins_stored"] += int(won.sum())
                f["wins_final"] += int((nxt[won, -1] == 0.5).sum()) if nxt.ndim == 2 else 0
                super().remember(obs, actions, rewards, next_obs, dones)

        class MazeVectorEnv(old["MazeVectorEnv"]):
            def __init__(self, *args, **kwargs):
                super().__init__(*args, **kwargs)
                spy.rats = self if spy.rats is None else spy.rats  # the first one built: the rats

            def step(self, actions):
                if self is spy.rats:  # not another env (an evaluation of the student's own)
                    chosen = np.concatenate(spy.pending) if spy.pending else None
                    f["steps"] += 1
                    f["followed"] += int(chosen is not None and np.array_equal(np.asarray(actions).reshape(-1), chosen))
                    if f["steps"] > 1 and f["updates"] > 0:  # updates since the previous step (not a warm-up)
                        _keep(f["per_step"], f["updates"] - spy.mark, 10)
                    spy.pending, spy.mark = [], f["updates"]  # each step needs its own epsilon_greedy call(s)
                out = super().step(actions)
                if self is spy.rats:
                    ended = np.asarray(out[2], dtype=bool).reshape(-1)
                    won = np.asarray(out[4]["status"]).reshape(-1)[ended] == "win"  # in rat order
                    f["games"], f["won"] = f["games"] + int(ended.sum()), f["won"] + int(won.sum())
                    window = max(1, np.asarray(out[0]).shape[-1] // 2)  # n_cells // 2 finished games
                    spy.recent = (spy.recent + [bool(w) for w in won])[-window:]
                return out

        for cls, base in ((ReplayMemory, old["ReplayMemory"]), (MazeVectorEnv, old["MazeVectorEnv"])):
            cls.__name__, cls.__qualname__, cls.__module__ = base.__name__, base.__name__, base.__module__
        self.saved = old
        self.ns.update(
            dqn_update=dqn_update,
            epsilon_greedy=epsilon_greedy,
            greedy_wins=greedy_wins,
            ReplayMemory=ReplayMemory,
            MazeVectorEnv=MazeVectorEnv,
        )
        return self

    def __exit__(self, *exc):
        self.ns.update(self.saved)
        return False


def history_summary(history) -> dict:
    """What the grader reads of a history ``train_dqn`` returned: its flags and the rows' numeric columns (at most
    400 rows; a value that is no number reads as None)."""
    import numpy as np

    h = history if isinstance(history, dict) else {}
    rows = h.get("rows") if isinstance(h.get("rows"), list) else []

    def column(key):
        def ok(v):
            return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)

        return [float(r[key]) if isinstance(r, dict) and ok(r.get(key)) else None for r in rows[:400]]

    return {
        "solved": h.get("solved") is True,
        "updates": h.get("updates"),
        "rows": column("update"),
        "games": column("games"),
        "wins": column("wins"),
        "win_rate": column("win_rate"),
    }
