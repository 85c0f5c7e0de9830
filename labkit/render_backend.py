"""Which OpenGL backend MuJoCo renders through, chosen per platform before ``mujoco`` is imported.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, so the choice has to be made
first (``labkit.setup`` and ``labkit.humanoid`` call :func:`configure`). The rule:

- ``MUJOCO_GL`` set by the user wins (dropped, with a message, only when this platform's MuJoCo
  rejects it, e.g. ``egl`` on macOS, where ``import mujoco`` would fail);
- Linux without a display (no ``DISPLAY``/``WAYLAND_DISPLAY``: a server, a container, CI):
  ``egl`` (GPU or Mesa's software EGL); ``osmesa`` when libEGL is missing but libOSMesa is there;
- everywhere else the platform default, i.e. ``MUJOCO_GL`` left unset: CGL on macOS (GLFW as
  MuJoCo's own fallback), GLFW on Windows (WGL) and on a Linux desktop (GLX).

When no backend can render, :func:`make_renderer` prints one message naming the fix and returns a
placeholder whose frames say why, so a lesson's video cell shows the reason and nothing else fails.
"""

from __future__ import annotations

import ctypes.util
import os
import platform
import sys
from dataclasses import dataclass
from typing import Callable, Mapping

# What each platform's MuJoCo accepts in MUJOCO_GL (mujoco/rendering/classic/gl_context.py).
_COMMON = ("", "glfw", "enable", "enabled", "on", "true", "1", "disable", "disabled", "off", "false", "0")
VALID = {"Linux": _COMMON + ("glx", "egl", "osmesa"), "Windows": _COMMON + ("wgl",), "Darwin": _COMMON + ("cgl",)}
DEFAULT_NAME = {"Darwin": "CGL (GLFW fallback)", "Windows": "GLFW/WGL", "Linux": "GLFW/GLX"}


@dataclass(frozen=True)
class Choice:
    """``backend``: the MUJOCO_GL value to use (None = leave unset: the platform default)."""

    backend: str | None
    reason: str
    drop_user_value: bool = False  # the user's MUJOCO_GL is invalid here and must be removed

    def describe(self, system: str | None = None) -> str:
        system = system or platform.system()
        return self.backend or f"platform default, {DEFAULT_NAME.get(system, 'GLFW')}"


def choose(
    system: str | None = None,
    environ: Mapping[str, str] | None = None,
    find_library: Callable[[str], str | None] = ctypes.util.find_library,
) -> Choice:
    """The backend for this platform; ``system``/``environ``/``find_library`` are injectable for tests."""
    system = system or platform.system()
    environ = os.environ if environ is None else environ
    user = environ.get("MUJOCO_GL")
    if user is not None:
        value = user.lower().strip()
        if value in VALID.get(system, _COMMON):
            return Choice(value or None, f"MUJOCO_GL={user!r} set by the user")
        return Choice(
            None,
            f"MUJOCO_GL={user!r} is not available on {system}; using the platform default instead",
            drop_user_value=True,
        )
    if system != "Linux":
        return Choice(None, f"{system}: the platform's own OpenGL")
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return Choice(None, "Linux with a display: GLFW over GLX")
    if find_library("EGL"):
        return Choice("egl", "Linux without a display: headless EGL")
    if find_library("OSMesa"):
        return Choice("osmesa", "Linux without a display and no libEGL: OSMesa software rendering")
    return Choice("egl", "Linux without a display, and neither libEGL nor libOSMesa was found")


def configure(environ: dict | None = None, system: str | None = None) -> Choice:
    """Apply :func:`choose` to the environment (before ``import mujoco``); says so if it is too late."""
    environ = os.environ if environ is None else environ
    choice = choose(system, environ)
    if choice.drop_user_value:
        _say_once(f"labkit: {choice.reason}.")
        environ.pop("MUJOCO_GL", None)
    elif choice.backend and "MUJOCO_GL" not in environ:
        environ["MUJOCO_GL"] = choice.backend
    active = active_backend()
    if active is not None and choice.backend and active != choice.backend:
        _say_once(
            f"labkit: mujoco was imported before labkit and renders through {active}, not "
            f"{choice.backend}; restart the kernel and run the setup cell first."
        )
    return choice


_said: set[str] = set()


def _say_once(message: str) -> None:
    """Print a message once per process (configure runs at ``import labkit`` and again in setup)."""
    if message not in _said:
        _said.add(message)
        print(message, file=sys.stderr)


def active_backend() -> str | None:
    """The backend an already-imported mujoco uses ("egl", "glfw", "osmesa", "cgl"), else None."""
    gl = sys.modules.get("mujoco.rendering.classic.gl_context")
    cls = getattr(gl, "GLContext", None)
    module = getattr(cls, "__module__", "") or ""
    return module.rsplit(".", 1)[-1] if module.startswith("mujoco.") else None


def fix_hint(system: str | None = None, environ: Mapping[str, str] | None = None) -> str:
    """What to do when nothing renders, for this platform."""
    system = system or platform.system()
    environ = os.environ if environ is None else environ
    if system == "Darwin":
        return (
            "run Jupyter from a logged-in desktop session (CGL needs one; not over ssh), or set "
            "MUJOCO_GL=glfw before starting Jupyter"
        )
    if system == "Windows":
        return (
            "update the graphics driver (MuJoCo needs OpenGL 2.0 or newer through WGL); in a VM or "
            "remote desktop without GPU, run the lesson on another machine or in the course's Linux setup"
        )
    display = environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")
    user = environ.get("MUJOCO_GL", "").lower()
    if user and user != "egl" and not display:
        return f"unset MUJOCO_GL={user} (without a display labkit renders through EGL)"
    if display:
        return (
            "install OpenGL: `sudo apt-get install libgl1 libglx-mesa0`, or render headless with "
            "MUJOCO_GL=egl (`sudo apt-get install libegl1`)"
        )
    return (
        "install headless OpenGL: `sudo apt-get install libegl1 libgl1-mesa-dri` (or libosmesa6 and "
        "MUJOCO_GL=osmesa), or start Jupyter under a virtual display: `xvfb-run -a jupyter lab`"
    )


class NoRenderer:
    """Stands in for ``mujoco.Renderer`` when no backend works: its frames carry the message."""

    def __init__(self, height: int, width: int, message: str):
        self.height, self.width, self.message = height, width, message
        self._frame = None

    def update_scene(self, *args, **kwargs) -> None:
        pass

    def render(self):
        if self._frame is None:
            self._frame = message_frame(self.message, self.height, self.width)
        return self._frame.copy()

    def close(self) -> None:
        pass


def message_frame(text: str, height: int, width: int):
    """An RGB frame (height, width, 3) showing ``text`` on grey, drawn by matplotlib's Agg."""
    import textwrap

    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width / 100, height / 100), dpi=100, facecolor="0.85")
    FigureCanvasAgg(fig)
    wrapped = textwrap.fill(text, width=max(20, width // 7))
    fig.text(0.5, 0.5, wrapped, ha="center", va="center", fontsize=7, wrap=True)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[:height, :width, :3])


_failure: str | None = None  # the first failure's message: later renderers fail the same way


def make_renderer(model, height: int, width: int):
    """``mujoco.Renderer(model, height, width)``, or a :class:`NoRenderer` after one clear message."""
    global _failure
    if _failure is None:
        import mujoco

        try:
            return mujoco.Renderer(model, height, width)
        except Exception as exc:  # ImportError, mujoco.FatalError, RuntimeError, GLFWError: all mean "no GL"
            backend = active_backend() or os.environ.get("MUJOCO_GL") or "the platform default"
            _failure = (
                f"no video: MuJoCo could not render through {backend}. Fix: {fix_hint()}; then "
                "restart the kernel. Everything else in the lesson works without video."
            )
            print(f"labkit: {_failure}\n  ({type(exc).__name__}: {str(exc).strip()[:300]})", file=sys.stderr)
    return NoRenderer(height, width, _failure)
