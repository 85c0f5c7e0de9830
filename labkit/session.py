"""``labkit.setup(seed, lesson)``: the one call of every lesson's setup cell."""

from __future__ import annotations

import platform
import random

from labkit import render_backend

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


def setup(seed: int = 0, lesson: str | None = None, threads: int | None = None, quiet: bool = False) -> int:
    """Prepare the kernel for a lesson: MuJoCo's rendering backend, seeds, thread count, versions.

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
    if not quiet:
        print(
            f"labkit ready · lesson {lesson or '?'} · seed {seed} · python {platform.python_version()} · "
            f"numpy {np.__version__} · torch {torch.__version__} ({torch.get_num_threads()} threads) · "
            f"MuJoCo GL {gl.describe()}"
        )
    return seed
