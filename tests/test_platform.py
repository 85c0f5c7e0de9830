"""Rendering on the platforms students have: the backend choice per platform (simulated), and real
frames on Linux through EGL (headless) and through GLFW under a virtual display (Xvfb), plus the
lesson's video path when no backend can render."""

from __future__ import annotations

import ctypes.util
import json
import os
import platform
import shutil
import subprocess
import sys

import pytest
from conftest import REPO, require

from labkit import render_backend


def HAS_EGL(name):
    return {"EGL": "libEGL.so.1"}.get(name)


def HAS_OSMESA(name):
    return {"OSMesa": "libOSMesa.so.8"}.get(name)


def HAS_NONE(name):
    return None


@pytest.mark.parametrize(
    "system, environ, libs, backend",
    [
        ("Darwin", {}, HAS_EGL, None),  # macOS: CGL/GLFW, never EGL
        ("Windows", {}, HAS_EGL, None),  # Windows: GLFW/WGL, never EGL
        ("Linux", {"DISPLAY": ":0"}, HAS_EGL, None),  # Linux desktop: GLFW/GLX
        ("Linux", {"WAYLAND_DISPLAY": "wayland-0"}, HAS_EGL, None),
        ("Linux", {}, HAS_EGL, "egl"),  # server, container, CI
        ("Linux", {}, HAS_OSMESA, "osmesa"),  # no libEGL: software fallback
        ("Linux", {}, HAS_NONE, "egl"),  # nothing found: EGL, whose failure names the fix
        ("Linux", {"MUJOCO_GL": "osmesa"}, HAS_EGL, "osmesa"),  # the user's choice wins
        ("Linux", {"DISPLAY": ":0", "MUJOCO_GL": "egl"}, HAS_EGL, "egl"),
        ("Darwin", {"MUJOCO_GL": "cgl"}, HAS_NONE, "cgl"),
    ],
)
def test_backend_choice_per_platform(system, environ, libs, backend):
    choice = render_backend.choose(system, environ, find_library=libs)
    assert choice.backend == backend, choice
    assert not choice.drop_user_value


@pytest.mark.parametrize("system", ["Darwin", "Windows"])
def test_user_egl_is_dropped_where_mujoco_rejects_it(system):
    """MUJOCO_GL=egl on macOS/Windows would make `import mujoco` raise: labkit removes it and says so."""
    env = {"MUJOCO_GL": "egl"}
    choice = render_backend.configure(env, system)
    assert choice.drop_user_value and choice.backend is None and "MUJOCO_GL" not in env
    assert "not available" in choice.reason


@pytest.mark.parametrize("system", ["Darwin", "Windows", "Linux"])
def test_setup_picks_no_egl_on_macos_windows(system, monkeypatch, capsys):
    """labkit.setup with DISPLAY unset: EGL on a headless Linux only, the platform default elsewhere."""
    import torch  # noqa: F401 — setup imports it; loaded first, so torch's own platform check sees Linux

    import labkit

    monkeypatch.setattr(platform, "system", lambda: system)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    labkit.setup(0)
    ready = capsys.readouterr().out
    if system == "Linux":
        assert os.environ.get("MUJOCO_GL") in ("egl", "osmesa") and "MuJoCo GL" in ready
    else:
        assert "MUJOCO_GL" not in os.environ, os.environ.get("MUJOCO_GL")
        assert "platform default" in ready


# A short walk of the humanoid rendered as the lesson's video cell does it (Simulator.play + video_html).
RENDER = """
import json, sys
import numpy as np
import labkit
from labkit import render_backend
from labkit.humanoid import Simulator, WalkingExpert
from labkit.humanoid.plots import video_html
expert = WalkingExpert()
sim = Simulator()
targets = expert.splice_cycle(expert.gait_cycle(dt=0.01)[1])[:24]
clip = sim.play(targets, expert.initial_pelvis(), render_every=4, width=160, height=120)
frames = np.stack(clip.frames)
html = video_html(clip.frames, fps=25).data
print(json.dumps({"backend": render_backend.active_backend(), "real": type(sim._renderer).__name__ == "Renderer",
                  "n": len(frames), "shape": list(frames.shape[1:]), "std": float(frames.std()),
                  "moves": float(np.abs(frames[-1].astype(float) - frames[0]).mean()),
                  "video": html.startswith("<video") and len(html) > 2000}))
"""


def render_in_fresh_python(env_changes: dict, prefix: tuple = ()) -> tuple[dict, str]:
    """Run RENDER in a new interpreter (MuJoCo picks its backend once per process)."""
    env = {
        k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")
    }
    env.update(env_changes)
    proc = subprocess.run(
        [*prefix, sys.executable, "-c", RENDER], cwd=REPO, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1]), proc.stderr


def assert_real_frames(got: dict, backend: str):
    assert got["backend"] == backend and got["real"], got
    assert got["n"] == 6 and got["shape"] == [120, 160, 3]
    assert got["std"] > 10, "the frames show a scene, not a blank"
    assert got["moves"] > 0.1, "the camera follows a moving robot"
    assert got["video"]


@pytest.mark.skipif(sys.platform != "linux", reason="EGL rendering is the Linux headless path")
def test_frames_through_egl_headless():
    require(ctypes.util.find_library("EGL") is not None, "no libEGL: install `libegl1` (tools/install.sh does)")
    got, _ = render_in_fresh_python({})
    assert_real_frames(got, "egl")


@pytest.mark.skipif(sys.platform != "linux", reason="Xvfb is a Linux virtual display")
def test_frames_through_glfw_under_xvfb():
    """A Linux desktop's path: DISPLAY set, MUJOCO_GL unset, so MuJoCo's default GLFW over GLX."""
    require(shutil.which("xvfb-run") is not None, "no xvfb-run: install `xvfb` (tools/install.sh does)")
    got, _ = render_in_fresh_python({}, prefix=("xvfb-run", "-a", "-s", "-screen 0 640x480x24"))
    assert_real_frames(got, "glfw")


@pytest.mark.skipif(sys.platform != "linux", reason="GLFW without a display fails only where X11 is the display")
def test_no_backend_the_video_cell_says_why():
    """GLFW without any display cannot render: one message naming the fix; the video cell still
    produces a video, whose frames carry the message; nothing raises."""
    got, err = render_in_fresh_python({"MUJOCO_GL": "glfw"})
    assert got["backend"] == "glfw" and not got["real"], got
    assert got["n"] == 6 and got["std"] > 5 and got["video"], "placeholder frames with text"
    assert err.count("labkit: no video:") == 1 and "Fix:" in err and "unset MUJOCO_GL" in err
    frame = render_backend.message_frame("no video: test", 120, 160)
    assert frame.shape == (120, 160, 3) and frame.min() < 100 < frame.max()


@pytest.mark.parametrize(
    "system, environ, words",
    [
        ("Darwin", {}, "desktop session"),
        ("Windows", {}, "graphics driver"),
        ("Linux", {"DISPLAY": ":0"}, "libgl1"),
        ("Linux", {}, "libegl1"),
        ("Linux", {"MUJOCO_GL": "glfw"}, "unset MUJOCO_GL"),
    ],
)
def test_fix_hint_names_the_platforms_fix(system, environ, words):
    assert words in render_backend.fix_hint(system, environ)
