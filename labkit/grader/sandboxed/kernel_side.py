"""Code the grader sends INTO the student's kernel (as text, never imported there from labkit,
which the student may have patched). It restores the builtins, numpy and torch saved by the guard
cell (see ``labkit.grader.sandboxed.prepare``), calls one probe and publishes plain JSON as one display
message of its own MIME type, tagged with a nonce made for this probe: no file, no new socket, so a
kernel whose files or descriptors are exhausted still reports. Several probes may run in one
execute request (:func:`labkit.grader.sandboxed.probe.batch_code`): each publishes its own message and, with
``timeout``, is stopped by its own timer (SIGALRM) so one endless probe does not eat the others' time.

Encoding of values: bool/int/float/str/None as JSON; lists and tuples as lists; dicts with str keys
as objects; numpy arrays, numpy scalars and torch tensors as ``{"__nd__": [dtype, shape, base64]}``;
anything else as ``{"__unsupported__": type name}``. Never pickle.

Trusted dependencies: ``trusted`` lists ``(names, source)`` of reference exercise cells. They are
executed in a copy of the notebook's globals (so they see its imports and each other) and their
names are bound in the notebook's globals for the duration of this probe only, then restored: the
student's function under test then calls the reference versions of the other exercises.

Fresh modules: while a probe runs (its helpers, its body, the student code it calls), ``labkit`` and
``labkit_hidden`` resolve to modules loaded anew — ``labkit.*`` from the installed files in ``labkit_dir``,
``labkit_hidden.*`` from the texts the grader sent (``support``) — by a finder put first on ``sys.meta_path``,
with whatever the notebook left in ``sys.modules`` under those names set aside and put back afterwards. So a
notebook that rebinds ``labkit.maze.TrainingWatch`` or a case generator changes nothing a probe uses. A case
that instruments the notebook's own modules (e.g. shorter episodes from the ``labkit.mbrl.make_env`` the student's
loop calls) finds them as ``labkit_hidden.notebook_modules``.
"""


def __labkit_probe(
    src, name, seed, nonce, cap, guard, trusted=(), helpers="", timeout=None, support=None, labkit_dir=None
):
    _saved = globals().get(guard)
    if isinstance(_saved, dict):  # undo monkeypatching of builtins / numpy / torch before probing
        for _mod, _attrs in _saved.items():
            for _k, _v in _attrs.items():
                try:
                    if getattr(_mod, _k, None) is not _v:
                        setattr(_mod, _k, _v)
                except Exception:
                    pass
    import base64 as _b64
    import json as _json
    import signal as _signal
    import time as _time

    import numpy as _np

    class _Overtime(BaseException):
        """This probe's own time limit (a BaseException: ``except Exception`` in student code can't eat it)."""

    def _overtime(signum, frame):
        raise _Overtime()

    _t0 = _time.monotonic()

    _count = [0]

    def enc(x, depth=0):
        _count[0] += 1
        if depth > 12 or _count[0] > 200000:
            return {"__unsupported__": "too deeply nested or too many values"}
        t = type(x)
        if x is None or t in (bool, str):
            return x if t is not str else x[:20000]
        if t is int:
            return x if -(2**53) < x < 2**53 else float(x)
        if t is float:
            return x
        if t in (list, tuple):
            return [enc(v, depth + 1) for v in x[:100000]]
        if t is dict:
            return {k: enc(v, depth + 1) for k, v in list(x.items())[:10000] if type(k) is str}
        if hasattr(x, "state_dict") and callable(getattr(type(x), "state_dict", None)) and depth == 0:
            x = dict(x.state_dict())
            return {k: enc(v, depth + 1) for k, v in x.items() if type(k) is str}
        arr = None
        try:
            import torch as _torch

            if isinstance(x, _torch.Tensor):
                arr = _torch.Tensor.numpy(
                    _torch.Tensor.cpu(_torch.Tensor.detach(x)).float()
                    if x.dtype in (_torch.bfloat16, _torch.float16)
                    else _torch.Tensor.cpu(_torch.Tensor.detach(x))
                )
        except ImportError:
            pass
        if arr is None and isinstance(x, (_np.ndarray, _np.generic)):
            arr = (
                _np.ndarray.copy(_np.asarray(x).view(_np.ndarray))
                if isinstance(x, _np.ndarray)
                else _np.asarray(x.item())
            )
        if arr is None:
            return {"__unsupported__": t.__name__}
        arr = _np.ascontiguousarray(arr)
        kind = arr.dtype.kind
        if kind == "b":
            arr = arr.astype(_np.bool_)
        elif kind in "iu":
            arr = arr.astype(_np.int64)
        elif kind == "f":
            arr = arr.astype(_np.float64)
        else:
            return {"__unsupported__": f"array of dtype {arr.dtype}"}
        return {"__nd__": [arr.dtype.str, list(arr.shape), _b64.b64encode(arr.tobytes()).decode("ascii")]}

    def safe(text_fn):
        try:
            return str(text_fn())[:600]
        except BaseException:
            return "?"

    import importlib.machinery as _machinery
    import os as _os
    import sys as _sys

    _ours = ("labkit", "labkit_hidden")

    class _Fresh:
        """labkit from its files and labkit_hidden from the grader's texts, loaded anew for this probe."""

        def find_spec(self, fullname, path=None, target=None):
            parts = fullname.split(".")
            if parts[0] == "labkit_hidden":
                if len(parts) == 1:
                    spec = _machinery.ModuleSpec(fullname, self, origin="labkit_hidden", is_package=True)
                    spec.submodule_search_locations = []
                    return spec
                if len(parts) == 2 and parts[1] in (support or {}):
                    return _machinery.ModuleSpec(fullname, self, origin=f"<labkit_hidden/{parts[1]}.py>")
                return None
            if parts[0] != "labkit" or not labkit_dir:
                return None
            base = _os.path.join(labkit_dir, *parts[1:])
            for file, package in ((_os.path.join(base, "__init__.py"), True), (base + ".py", False)):
                if _os.path.isfile(file):
                    spec = _machinery.ModuleSpec(fullname, self, origin=file, is_package=package)
                    spec.has_location = True
                    if package:
                        spec.submodule_search_locations = [base]
                    return spec
            return None

        def create_module(self, spec):
            return None

        def exec_module(self, module):
            spec = module.__spec__
            if spec.name == "labkit_hidden":  # what the notebook imported, for cases that instrument its world
                module.notebook_modules = dict(_theirs)
                return
            if spec.name.startswith("labkit_hidden."):
                code = support[spec.name.split(".")[1]]
            else:
                module.__file__ = spec.origin
                with open(spec.origin, encoding="utf-8") as fh:
                    code = fh.read()
            exec(compile(code, spec.origin, "exec"), module.__dict__)

    _theirs = {k: _sys.modules.pop(k) for k in list(_sys.modules) if k.split(".")[0] in _ours}
    _finder = _Fresh()
    _sys.meta_path.insert(0, _finder)

    ns = globals()
    scope = {}
    _missing = object()
    _bound = {}
    try:
        if trusted:
            _tns = dict(ns)
            try:
                for _names, _src in trusted:
                    exec(compile(_src, "<reference exercise>", "exec"), _tns)
            except BaseException as _e:
                raise RuntimeError(
                    f"the grader could not define the reference versions of the exercises this one "
                    f"uses ({type(_e).__name__}: {safe(lambda: _e)}); keep the setup cell's "  # noqa: F821 — ruff#6878: the lambda runs inside the handler
                    "imports and names"
                ) from None
            for _names, _src in trusted:
                for _n in _names:
                    if _n in _tns:
                        _bound.setdefault(_n, ns.get(_n, _missing))
                        ns[_n] = _tns[_n]
        if helpers:
            exec(helpers, scope)
        exec(src, scope)
        if timeout:  # probes sent together: each gets its own time limit, here in the kernel
            _old_handler = _signal.signal(_signal.SIGALRM, _overtime)
            _signal.setitimer(_signal.ITIMER_REAL, timeout)
        try:
            result = {"ok": True, "value": enc(scope[name](ns, _np.random.default_rng(seed)))}
        finally:
            if timeout:
                _signal.setitimer(_signal.ITIMER_REAL, 0)
                _signal.signal(_signal.SIGALRM, _old_handler)
    except _Overtime:
        result = {"ok": False, "kind": "timeout", "message": f"ran longer than {timeout:.0f} s"}
    except NotImplementedError as exc:  # noqa: F841 — ruff#6878: the lambda runs inside the handler
        result = {"ok": False, "kind": "not-implemented", "message": safe(lambda: exc)}  # noqa: F821 — ruff#6878: the lambda runs inside the handler
    except KeyError as exc:  # noqa: F841 — ruff#6878: the lambda runs inside the handler
        result = {"ok": False, "kind": "missing", "message": safe(lambda: exc.args[0] if exc.args else "")}  # noqa: F821 — ruff#6878: the lambda runs inside the handler
    except BaseException as exc:  # SystemExit and KeyboardInterrupt inside an exercise included
        tb, line = exc.__traceback__, None
        while tb is not None:
            line, tb = tb.tb_lineno, tb.tb_next
        result = {
            "ok": False,
            "kind": "error",
            "type": safe(lambda: type(exc).__name__),  # noqa: F821 — ruff#6878: the lambda runs inside the handler
            "message": safe(lambda: exc),  # noqa: F821 — ruff#6878: the lambda runs inside the handler
            "line": line,
        }
    finally:
        if timeout:  # again, in case the timer fired while the inner block was restoring it
            _signal.setitimer(_signal.ITIMER_REAL, 0)
            _signal.signal(_signal.SIGALRM, _signal.SIG_DFL)
        for _n, _v in _bound.items():  # the student's own definitions again, for the next probe
            if _v is _missing:
                ns.pop(_n, None)
            else:
                ns[_n] = _v
        while _finder in _sys.meta_path:
            _sys.meta_path.remove(_finder)
        for _k in [k for k in list(_sys.modules) if k.split(".")[0] in _ours]:
            del _sys.modules[_k]
        _sys.modules.update(_theirs)
    data = _json.dumps(result)
    if len(data) > cap:
        data = _json.dumps({"ok": False, "kind": "too-large", "message": f"{len(data)} bytes"})
    _took = _time.monotonic() - _t0
    get_ipython().display_pub.publish(  # noqa: F821 — IPython's builtin in the kernel
        data={"text/x-labkit-evidence": data}, metadata={"labkit_nonce": nonce, "labkit_seconds": round(_took, 3)}
    )
