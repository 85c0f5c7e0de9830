"""The kit's kernel library: spies and small helpers that probes use INSIDE the student's kernel.

This file travels into the kernel as text with every probe (like the hidden module's ``@kernel``
helpers) and is executed in the probe's scope, so a probe calls ``OptimizerSpy(...)`` or
``Recorder(...)`` by name; it is never imported from labkit there (the student may have patched
labkit). Everything here is self-contained: imports inside functions, plain data out. In the grader's
process the same names are importable from :mod:`labkit.grader.authoring`, for reading and linting.

What a spy records is plain data (ints, floats, lists, dicts) meant for the probe's return value.
"""


class OptimizerSpy:
    """The optimizer a probe hands to student code, wrapping a real one.

    Records ``steps``, ``zero_grads``, ``unzeroed`` (steps taken with no ``zero_grad`` since the previous
    step: stale, accumulated gradients), ``lrs`` (the first param group's learning rate at each step)
    and ``grad_norms``: the gradient norm at the first ``keep`` steps — one per step, or with
    ``split=k`` one per stacked model (the parameters' leading dimension is the model). Everything else
    (``param_groups``, ``state_dict``, …) is the wrapped optimizer's."""

    def __init__(self, opt, params=None, keep=3, split=None):
        self.opt, self.params, self.keep, self.split = (
            opt,
            list(params if params is not None else [p for g in opt.param_groups for p in g["params"]]),
            keep,
            split,
        )
        self.steps, self.zero_grads, self.unzeroed, self.grad_norms, self.lrs, self._zeroed = 0, 0, 0, [], [], True

    def zero_grad(self, set_to_none=True):
        self.zero_grads += 1
        self._zeroed = True
        self.opt.zero_grad(set_to_none=set_to_none)

    def step(self, closure=None):
        if not self._zeroed:
            self.unzeroed += 1
        if len(self.grad_norms) < self.keep:
            self.grad_norms.append(grad_norm(self.params, self.split))
        if len(self.lrs) < 1000:
            self.lrs.append(float(self.opt.param_groups[0]["lr"]))
        self.steps += 1
        self._zeroed = False
        return self.opt.step() if closure is None else self.opt.step(closure)

    def __getattr__(self, name):
        return getattr(self.__dict__["opt"], name)

    def evidence(self):
        return {"steps": self.steps, "zero_grads": self.zero_grads, "unzeroed": self.unzeroed}


def grad_norm(params, split=None):
    """The gradient norm of ``params`` (a float), or with ``split=k`` a list of k norms, one per stacked
    model (leading dimension); parameters without a gradient count as zero."""
    sq = [0.0] * (split or 1)
    for p in params:
        if p.grad is None:
            continue
        g = p.grad.detach().double().pow(2)
        per = g.flatten(1).sum(1) if split else g.sum().reshape(1)
        sq = [a + float(b) for a, b in zip(sq, per)]
    norms = [v**0.5 for v in sq]
    return norms if split else norms[0]


class Recorder:
    """``with Recorder(ns, {"l2_penalty": summarize, ...}) as rec:`` wraps those names of the notebook's
    globals while the block runs and puts the originals back after it (even when it raises).

    Each call is recorded in ``rec.calls[name]`` as ``summarize(args)``, where ``args`` maps the
    original's parameter names to the values passed (defaults applied); ``summarize=None`` records
    ``None`` (a call count). ``after(args, result)`` — give ``{"name": (summarize, after)}`` — records the
    result too (in ``rec.results[name]``). Calls go through to the original unchanged. A name that is
    missing or not callable is left alone and recorded as never called."""

    def __init__(self, ns, watch, cap=10000):
        self.ns, self.watch, self.cap = ns, dict(watch), cap
        self.calls = {n: [] for n in self.watch}
        self.results = {n: [] for n in self.watch}
        self._saved = {}

    def _wrap(self, name, fn, summarize, after):
        import functools
        import inspect

        try:
            sig = inspect.signature(fn)
        except (TypeError, ValueError):
            sig = None
        calls, results, cap = self.calls[name], self.results[name], self.cap

        @functools.wraps(fn)
        def recorded(*args, **kwargs):
            a = {}
            if sig is not None:
                try:
                    b = sig.bind(*args, **kwargs)
                    b.apply_defaults()
                    a = dict(b.arguments)
                except TypeError:
                    a = {}
            if len(calls) < cap:
                calls.append(summarize(a) if summarize else None)
            result = fn(*args, **kwargs)
            if after and len(results) < cap:
                results.append(after(a, result))
            return result

        return recorded

    def __enter__(self):
        for name, how in self.watch.items():
            summarize, after = how if isinstance(how, tuple) else (how, None)
            fn = self.ns.get(name)
            if callable(fn):
                self._saved[name] = fn
                self.ns[name] = self._wrap(name, fn, summarize, after)
        return self

    def __exit__(self, *exc):
        self.ns.update(self._saved)
        return False

    def count(self, name):
        return len(self.calls[name])


class swapped:
    """``with swapped(ns, {"T": 2.0, "net": stand_in}):`` binds names in the notebook's globals for the
    block and restores them (a name that was absent is removed again)."""

    def __init__(self, ns, values):
        self.ns, self.values, self._missing = ns, dict(values), object()

    def __enter__(self):
        self.saved = {k: self.ns.get(k, self._missing) for k in self.values}
        self.ns.update(self.values)
        return self

    def __exit__(self, *exc):
        for k, v in self.saved.items():
            if v is self._missing:
                self.ns.pop(k, None)
            else:
                self.ns[k] = v
        return False


class patched:
    """``with patched(torch.optim.Adam, "step", lambda original: wrapper):`` replaces an attribute of a
    class or module by ``make(original)`` for the block and restores it — for what student code creates
    itself (an optimizer built inside the function under test is seen through its class)."""

    def __init__(self, owner, attr, make):
        self.owner, self.attr, self.make = owner, attr, make

    def __enter__(self):
        self.original = (
            self.owner.__dict__[self.attr] if isinstance(self.owner, type) else getattr(self.owner, self.attr)
        )
        setattr(self.owner, self.attr, self.make(self.original))
        return self

    def __exit__(self, *exc):
        setattr(self.owner, self.attr, self.original)
        return False


def optimizer_lrs(cls, params):
    """``with optimizer_lrs(torch.optim.Adam, net.parameters()) as lrs:`` — the learning rate of every
    ``cls.step`` taken by an optimizer holding any of ``params``, in order (a list that fills as the
    block runs)."""
    ids = {id(p) for p in params}
    lrs = []

    def make(original):
        def step(self, *args, **kwargs):
            if any(id(p) in ids for g in self.param_groups for p in g["params"]):
                lrs.append(float(self.param_groups[0]["lr"]))
            return original(self, *args, **kwargs)

        return step

    class _Lrs(patched):
        def __enter__(self):
            super().__enter__()
            return lrs

    return _Lrs(cls, "step", make)


class EnvRecorder:
    """A stand-in for a Gymnasium env (or anything with ``reset``/``step``) that records what the code under
    test did with it: ``resets``, ``steps``, the ``actions`` taken (as lists, up to ``cap``), the rewards
    returned and the episode ends. Every other attribute is the wrapped env's."""

    def __init__(self, env, cap=5000):
        self.__dict__.update(env=env, cap=cap, resets=0, steps=0, actions=[], rewards=[], ends=[])

    def reset(self, *args, **kwargs):
        self.resets += 1
        return self.env.reset(*args, **kwargs)

    def step(self, action):
        import numpy as _np

        out = self.env.step(action)
        self.steps += 1
        if len(self.actions) < self.cap:
            self.actions.append(_np.asarray(action, dtype=_np.float64).tolist())
            self.rewards.append(_np.asarray(out[1], dtype=_np.float64).tolist())
            if len(out) == 5:
                self.ends.append(_np.logical_or(out[2], out[3]).tolist())
        return out

    def __getattr__(self, name):
        return getattr(self.__dict__["env"], name)

    def evidence(self):
        return {
            "resets": self.resets,
            "steps": self.steps,
            "actions": self.actions,
            "rewards": self.rewards,
            "ends": self.ends,
        }


def params_of(module):
    """A module's parameters as a list of float64 tensors (detached copies), in ``parameters()`` order."""
    return [p.detach().double().clone() for p in module.parameters()]


def keep(values, v, cap, distinct=True):
    """Append ``v`` to the list ``values`` while it holds fewer than ``cap`` items — with ``distinct``, only a
    value not seen yet: the first few distinct values a spy saw (``keep(f["gammas"], float(gamma), 5)``)."""
    if len(values) < cap and not (distinct and v in values):
        values.append(v)


def hooked(cls, **hooks):
    """A subclass of ``cls`` whose methods run ``hook(self, call, *args, **kwargs)`` instead, where ``call``
    is the base class's method bound to ``self``: spy on a class the code under test builds itself, e.g.
    ``swapped(ns, {"Memory": hooked(ns["Memory"], remember=lambda self, call, *a: log(a) or call(*a))})``."""

    def method(name, hook):
        def hooked_method(self, *args, **kwargs):
            return hook(self, getattr(super(sub, self), name), *args, **kwargs)

        hooked_method.__name__ = name
        return hooked_method

    sub = type(cls.__name__, (cls,), {n: method(n, h) for n, h in hooks.items()})
    sub.__module__ = cls.__module__
    return sub


def sequential_with(*layers, params):
    """``nn.Sequential(*layers)`` with float32 parameters ``params[i]`` (arrays, in ``parameters()`` order),
    or ``params(shape)`` drawn per parameter (e.g. ``lambda s: rng.normal(0, 0.5, size=s)``)."""
    import torch

    net = torch.nn.Sequential(*layers)
    with torch.no_grad():
        for i, p in enumerate(net.parameters()):
            p.copy_(torch.tensor(params(tuple(p.shape)) if callable(params) else params[i], dtype=torch.float32))
    return net


def float_state(module):
    """A module's floating-point state (weights AND buffers such as BatchNorm's running statistics) as a
    list of float64 tensors, in ``state_dict()`` order: what a training step leaves behind."""
    return [t.detach().double() for t in module.state_dict().values() if t.is_floating_point()]


def draw_weights(module, rng):
    """Grader-set weights for every ``Linear`` and ``BatchNorm1d`` of ``module``, in module order, from the
    numpy Generator ``rng``: Linear weight N(0, 1/fan_in), bias N(0, 0.1); BatchNorm weight 1 + N(0, 0.3),
    bias and running mean N(0, 0.3), running variance U(0.5, 2)."""
    import torch

    with torch.no_grad():
        for m in module.modules():
            if isinstance(m, torch.nn.Linear):
                m.weight.copy_(torch.tensor(rng.normal(0, 1 / m.in_features**0.5, size=tuple(m.weight.shape))))
                m.bias.copy_(torch.tensor(rng.normal(0, 0.1, size=tuple(m.bias.shape))))
            elif isinstance(m, torch.nn.BatchNorm1d):
                for t in (m.weight, m.bias, m.running_mean):
                    t.copy_(torch.tensor(rng.normal(0, 0.3, size=tuple(t.shape))) + (1.0 if t is m.weight else 0.0))
                m.running_var.copy_(torch.tensor(rng.uniform(0.5, 2.0, size=tuple(m.running_var.shape))))
    return module
