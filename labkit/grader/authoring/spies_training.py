"""The kit's kernel-side spies for training runs and planners: sent into the kernel as text with every probe,
like ``spies.py`` (and after it, so its names are in scope), defined in the probe's scope. Self-contained:
imports inside functions, plain data out. In the grader's process, importable from ``labkit.grader.authoring``.
"""


def training_call(args, data=("obs", "act", "actions", "next_obs"), model=("model", "policy"), steps="n_steps"):
    """A ``Recorder`` summary of one call of a fit function (``Recorder(ns, {"fit_model": training_call})``):
    ``model``, ``optimizer`` and ``generator`` — the ids of the objects passed (the first present name of
    ``model``; 0 when ``optimizer``/``generator`` is None or absent), ``rows`` (length of the first data array),
    ``sums`` (each data array's sum: WHICH rows), ``steps`` (``args[steps]``) and ``lr`` (the optimizer's first
    param group's learning rate at the call; None without one). Judge it with ``fit_rows``."""
    import numpy as np

    arrays = [np.asarray(v, dtype=np.float64) for k, v in args.items() if k in data]

    def ident(k):
        return id(args[k]) if args.get(k) is not None else 0

    net = next((args[k] for k in model if k in args), None)
    try:
        lr = float(args["optimizer"].param_groups[0]["lr"])
    except (KeyError, AttributeError, IndexError, TypeError, ValueError):
        lr = None
    return {
        "model": id(net),
        "optimizer": ident("optimizer"),
        "generator": ident("generator"),
        "rows": int(len(arrays[0])),
        "sums": [float(x.sum()) for x in arrays],
        "steps": int(args[steps]),
        "lr": lr,
    }


def recorded(owner, attr, calls, summarize):
    """``patched(owner, attr, …)`` that appends ``summarize(*args, **kwargs)`` of every call to the list ``calls``
    before calling the original: ``with recorded(ns["Model"], "set_normalization", norms, lambda self, s: …):``."""

    def make(original):
        def method(*args, **kwargs):
            calls.append(summarize(*args, **kwargs))
            return original(*args, **kwargs)

        return method

    return patched(owner, attr, make)  # noqa: F821 — spies.py's, in scope in the kernel


class FirstStepSpy:
    """Dynamics ``f(obs, act)`` to hand to a planner, wrapping ``dynamics``: at each call whose rows all sit at one
    of the ``starts`` (a rollout's first step from those states) it records which start each row belongs to
    (``rows``) and the first actions tried there (``actions``, one row each). ``.evidence()``: both, as data."""

    def __init__(self, dynamics, starts):
        self.dynamics, self.starts, self.rows, self.actions = dynamics, starts, [], []

    def __call__(self, obs, act):
        if obs.ndim == 2 and obs.shape[-1] == self.starts.shape[-1]:
            gap = (obs[:, None, :] - self.starts[None]).abs().amax(-1)  # (M, B)
            if bool((gap.amin(1) < 1e-7).all()):
                self.rows += gap.argmin(1).tolist()
                self.actions.append(act.detach().reshape(len(obs), -1).clone())
        return self.dynamics(obs, act)

    def evidence(self):
        import torch

        return {"rows": self.rows, "actions": torch.cat(self.actions) if self.actions else torch.zeros(0, 1)}
