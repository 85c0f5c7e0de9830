"""``labkit.setup(seed, lesson)``: the one call of every lesson's setup cell."""

from __future__ import annotations

import platform
import random
import re
import sys

from labkit import registry, render_backend

_state = {"lesson": None, "seed": None}
# MuJoCo picks its OpenGL backend when it is first imported, and every lesson module that uses it is
# imported after `import labkit`: choosing here means the choice is made in time (the user's
# MUJOCO_GL wins; see labkit.render_backend).
render_backend.configure()


def current_lesson() -> str | None:
    return _state["lesson"]


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch (gymnasium and MuJoCo are seeded per env: ``env.reset(seed=...)``)."""
    random.seed(seed)
    import numpy as np

    np.random.seed(seed)
    try:
        import torch
    except ImportError:  # torch-free lessons still work
        return
    torch.manual_seed(seed)


def _jupyter_shell():
    """The IPython shell when this runs in a Jupyter kernel (JupyterLab, Notebook, nbclient), else None."""
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None else None
    return shell if shell is not None and "IPKernelApp" in getattr(shell, "config", {}) else None


_TEXT_BAR: list = []  # (class, trange), made once per process


def _text_bar_class():
    """tqdm for a notebook that leaves text behind: one ``text/plain`` display output per bar, updated in
    place (``update_display_data``) while it runs and left at its final line when it closes.

    tqdm's notebook bar is an ipywidget: a reopened notebook has no widget state, so JupyterLab shows
    "Error displaying widget: model not found" where it was, and the saved file, the report and the grader's
    copy hold only its first frame. tqdm's terminal bar would redraw with ``\\r`` on stderr (a red block
    in JupyterLab, every frame kept by nbclient) and, nested, with cursor moves a notebook cannot do."""
    if _TEXT_BAR:
        return tuple(_TEXT_BAR)
    from IPython.display import display
    from tqdm.asyncio import tqdm_asyncio  # tqdm.auto's base: async iteration works as there

    class tqdm_text(tqdm_asyncio):
        """A tqdm text bar drawn as one display output (see :func:`labkit.setup`)."""

        def __init__(self, *args, **kwargs):
            kwargs = dict(kwargs)
            kwargs.pop("display", None)  # tqdm.notebook's argument: this bar is always displayed
            kwargs["gui"] = True  # tqdm draws nothing itself; display() below does
            kwargs["disable"] = bool(kwargs.get("disable", False))
            kwargs.setdefault("mininterval", 0.5)  # a redraw is a message to the browser
            self._handle = None
            super().__init__(*args, **kwargs)
            if not self.disable and self.delay <= 0:
                self.display()

        def display(self, msg=None, pos=None):
            text = self.__str__() if msg is None else msg
            if self._handle is None:
                if not text:
                    return False
                self._handle = display({"text/plain": text}, raw=True, display_id=True)
            else:
                self._handle.update({"text/plain": text}, raw=True)
            return True

        def close(self):
            if self.disable:
                return
            leave = self.pos == 0 if self.leave is None else self.leave
            unfinished = bool(self.total) and self.n < self.total  # stopped by an error: keep where
            super().close()
            if self._handle is None:
                return
            if leave or unfinished:
                self._ema_dt = lambda: None  # the final line shows the overall rate
                self.display()
            else:
                self._handle.update({"text/plain": ""}, raw=True)

        def clear(self, *_, **__):
            pass

    def trange(*args, **kwargs):
        return tqdm_text(range(*args), **kwargs)

    _TEXT_BAR[:] = [tqdm_text, trange]
    return tqdm_text, trange


def use_text_progress_bars() -> None:
    """Make ``tqdm.auto`` (and ``tqdm.autonotebook``) give the text bar of :func:`_text_bar_class` from now
    on in this kernel. ``labkit.setup`` calls it before the setup cell's ``from tqdm.auto import tqdm``
    and before any labkit module that imports tqdm is loaded (they import it inside the function that
    draws the bar), so every bar of a lesson is text. ``tqdm.notebook`` is left alone: asked for by name,
    the widget is what one gets."""
    import tqdm.auto
    import tqdm.autonotebook

    bar, trange = _text_bar_class()
    for module in (tqdm.auto, tqdm.autonotebook):
        module.tqdm, module.trange = bar, trange


# The student version's stubs: `raise NotImplementedError("q1_l2_penalty is not written yet: replace ...")`
_STUB = re.compile(r"(q\w+?) is not written yet")


def _unwritten_exercise(shell, etype, value, tb, tb_offset=None):
    """IPython's handler of NotImplementedError (``set_custom_exc``): an unwritten exercise's stub shows one
    line that names the exercise instead of a traceback through the demo code that called it. The cell
    still fails (the kernel replies ``error``, so Run All stops there) with the same error output
    (``ename`` NotImplementedError, the stub's ``evalue``) that the grader and the report read; any other
    NotImplementedError gets IPython's usual traceback."""
    m = _STUB.match(str(value))
    if m is None:
        shell.showtraceback((etype, value, tb), tb_offset=tb_offset)
        return None
    frame = tb
    while frame.tb_next is not None:
        frame = frame.tb_next
    code = frame.tb_frame.f_code
    if code.co_name == "<module>":  # the stub is this cell's own code
        line = f"{m.group(1)} is not written yet: replace the `raise NotImplementedError` line in this cell."
    else:
        line = (
            f"Stopped: this cell calls {code.co_name}() of {m.group(1)}, which is not written yet. Write it in "
            "its exercise cell, run that cell, then run this one again."
        )
    stb = [f"\x1b[1;31mNotImplementedError\x1b[0m: {line}"]
    shell._showtraceback(etype, value, stb)  # the kernel's error output, as showtraceback sends it
    return None


def setup(
    seed: int = 0,
    lesson: str | None = None,
    threads: int | None = None,
    quiet: bool = False,
) -> int:
    """Prepare the kernel for a lesson: MuJoCo's rendering backend, seeds, thread count, versions; in a
    Jupyter kernel also text progress bars (:func:`use_text_progress_bars`) and one-line messages for
    unwritten exercises (:func:`_unwritten_exercise`).

    Args:
        seed: seeds python's ``random``, numpy's global RNG and torch.
        lesson: the lesson stem (``"03_maze_dqn"``), so ``check(...)`` knows which checks to run.
        threads: torch intra-op threads (default 1: the course's networks are tiny, and extra threads
            only add synchronisation — 20× slower per step measured on a busy 2-core laptop).
    Returns the seed.
    """
    gl = render_backend.configure()  # EGL only on Linux without a display; see labkit.render_backend
    try:
        import numpy as np
        import torch
    except ImportError as exc:
        raise ImportError(
            f"labkit needs {exc.name}: run `pip install -r environment.txt` from the course "
            "folder, then restart the kernel."
        ) from None
    torch.set_num_threads(threads or 1)
    seed_everything(seed)
    _state.update(lesson=lesson, seed=seed)
    shell = _jupyter_shell()
    if shell is not None:
        use_text_progress_bars()
        shell.set_custom_exc((NotImplementedError,), _unwritten_exercise)
    if not quiet:
        # the GL backend only where the lesson renders with MuJoCo (its COURSE row sets MUJOCO_GL), or
        # where the lesson is not known
        renders = lesson not in registry.COURSE or "MUJOCO_GL" in registry.COURSE[lesson]
        print(
            f"labkit ready · lesson {lesson or '?'} · seed {seed} · python {platform.python_version()} · "
            f"numpy {np.__version__} · torch {torch.__version__} ({torch.get_num_threads()} threads)"
            + (f" · MuJoCo GL {gl.describe()}" if renders else "")
        )
    return seed
