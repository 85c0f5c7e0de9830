"""A JupyterLab server and a Chromium page driving it (Playwright, sync API), for tests/test_browser.py.

The server runs in a temporary root with its own config, settings, workspaces and runtime folders (so
nobody's JupyterLab settings change what the test sees); the page talks to JupyterLab through
``window.jupyterapp`` (``--LabApp.expose_app_in_browser``) for what a student does with the menus:
restart and run all, save, close, reopen.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

# JupyterLab settings for a test: every cell in the DOM (no windowing), no news or update toasts.
SETTINGS = {
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": {"windowingMode": "none"},
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings": {
        "fetchNews": "false",
        "checkForUpdates": False,
    },
}

# The open notebook's state, read from JupyterLab's own model.
STATE_JS = """() => {
  const nb = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  if (!nb || !nb.content || !nb.sessionContext) return null;
  const cells = nb.content.widgets.filter(c => c.model.type === 'code');
  const prompt = c => ((c.promptNode || (c.inputArea && c.inputArea.promptNode) || {}).textContent || '');
  const kernel = nb.sessionContext.session && nb.sessionContext.session.kernel;
  return {
    ready: nb.sessionContext.isReady && nb.context.isReady,
    status: kernel ? kernel.status : null,
    busy: cells.filter(c => prompt(c).includes('*')).length,
    run: cells.filter(c => c.model.executionCount !== null).length,
    cells: cells.length,
    dirty: nb.context.model.dirty,
    path: nb.context.path,
  };
}"""

# Per code cell: its source's first line and the text of its rendered outputs, plus the counts the test
# asserts on (images loaded, videos, widget errors).
OUTPUTS_JS = """() => {
  const nb = window.jupyterapp.shell.currentWidget;
  return nb.content.widgets.filter(c => c.model.type === 'code').map(c => {
    const area = c.node.querySelector('.jp-OutputArea');
    const imgs = area ? [...area.querySelectorAll('img')] : [];
    return {
      source: c.model.sharedModel.getSource(),
      text: area ? area.textContent : '',
      images: imgs.length,
      images_loaded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
      videos: area ? area.querySelectorAll('video').length : 0,
      widget_errors: area ? (area.textContent.match(/Error displaying widget/g) || []).length : 0,
    };
  });
}"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Lab:
    """``jupyter lab`` on a free port with a token, serving ``root``; stop() ends it and its kernels."""

    def __init__(self, root: Path, home: Path, log: Path):
        self.root, self.token, self.port = Path(root), secrets.token_hex(16), free_port()
        settings = home / "settings"
        for name, value in SETTINGS.items():
            (settings / name).parent.mkdir(parents=True, exist_ok=True)
            (settings / name).write_text(json.dumps(value))
        env = dict(
            os.environ,
            JUPYTER_CONFIG_DIR=str(home / "config"),
            JUPYTER_RUNTIME_DIR=str(home / "runtime"),
            JUPYTERLAB_SETTINGS_DIR=str(settings),
            JUPYTERLAB_WORKSPACES_DIR=str(home / "workspaces"),
            PYTHONUNBUFFERED="1",
        )
        self.log = log
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "jupyter",
                "lab",
                "--no-browser",
                "--allow-root",  # CI containers run as root
                "--ServerApp.open_browser=False",
                "--ServerApp.ip=127.0.0.1",
                f"--ServerApp.port={self.port}",
                "--ServerApp.port_retries=0",
                f"--IdentityProvider.token={self.token}",
                f"--ServerApp.root_dir={self.root}",
                "--LabApp.expose_app_in_browser=True",
                "--LabApp.news_url=",
                "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
            ],
            cwd=self.root,
            env=env,
            stdout=open(log, "wb"),
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.base = f"http://127.0.0.1:{self.port}"
        deadline = time.monotonic() + 120
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"jupyter lab exited {self.proc.returncode}:\n{log.read_text()[-3000:]}")
            try:
                with urllib.request.urlopen(f"{self.base}/api/status?token={self.token}", timeout=5) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"jupyter lab did not answer in 120 s:\n{log.read_text()[-3000:]}")
            time.sleep(0.5)

    def api(self, path: str):
        with urllib.request.urlopen(f"{self.base}{path}?token={self.token}", timeout=10) as r:
            return json.loads(r.read())

    def url(self, notebook: str) -> str:
        return f"{self.base}/lab/tree/{notebook}?token={self.token}&reset"

    def stop(self) -> None:
        if self.proc.poll() is None:
            # SIGTERM: the server stops at once; SIGINT asks "shut down? (y/n)" first, and under pytest-xdist
            # (no terminal) two of them left it running until the 30 s below ran out
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)


class Student:
    """What a student does in JupyterLab, on one Playwright page."""

    def __init__(self, page, lab: Lab):
        self.page, self.lab = page, lab

    def state(self) -> dict | None:
        return self.page.evaluate(STATE_JS)

    def open(self, notebook: str, timeout: float = 120) -> None:
        """Open the notebook (a fresh page load: no widget state from before) and wait for its kernel."""
        self.page.goto(self.lab.url(notebook))
        self.page.wait_for_function(
            """(path) => { const nb = window.jupyterapp && window.jupyterapp.shell.currentWidget;
              return nb && nb.context && nb.context.path === path && nb.sessionContext && nb.sessionContext.isReady
                && nb.sessionContext.session && nb.sessionContext.session.kernel
                && nb.sessionContext.session.kernel.status === 'idle'; }""",
            arg=notebook,
            timeout=timeout * 1000,
            polling=500,
        )

    def restart_run_all(self, timeout: float) -> float:
        """Kernel → Restart Kernel and Run All Cells…, confirm, and wait until every queued cell ran (or Run
        All stopped at an error). Returns the seconds it took."""
        start = time.monotonic()
        self.page.evaluate("() => { window.jupyterapp.commands.execute('notebook:restart-run-all'); }")
        self.page.locator(".jp-Dialog .jp-mod-accept").click(timeout=30_000)
        self.page.wait_for_function(
            "() => document.querySelectorAll('.jp-Dialog').length === 0", timeout=30_000, polling=200
        )
        quiet, started = 0, False
        while quiet < 3:  # once cells ran: idle with nothing queued three polls in a row (it idles between cells)
            if time.monotonic() - start > timeout:
                raise TimeoutError(f"run all did not finish in {timeout:.0f} s: {self.state()}")
            s = self.state() or {}
            started = started or s.get("busy", 0) > 0 or s.get("run") == s.get("cells")
            quiet = quiet + 1 if started and s.get("status") == "idle" and s.get("busy") == 0 else 0
            time.sleep(1)
        return time.monotonic() - start

    def save(self) -> None:
        self.page.evaluate("() => window.jupyterapp.commands.execute('docmanager:save')")
        self.page.wait_for_function(
            "() => !window.jupyterapp.shell.currentWidget.context.model.dirty", timeout=30_000, polling=200
        )

    def close_and_shutdown(self) -> None:
        """Shut the kernel down and close the tab, as File → Close and Shut Down Notebook does; wait until the
        server no longer lists that kernel (other notebooks' kernels may still run: they are not waited for)."""
        kernel = self.page.evaluate(
            """async () => { const nb = window.jupyterapp.shell.currentWidget;
              const k = nb.sessionContext.session && nb.sessionContext.session.kernel;
              const id = k ? k.id : null;
              await nb.sessionContext.shutdown(); nb.close(); return id; }"""
        )
        deadline = time.monotonic() + 30
        while kernel in {k["id"] for k in self.lab.api("/api/kernels")}:
            if time.monotonic() > deadline:
                raise TimeoutError(f"the notebook's kernel {kernel} was still running 30 s after Close and Shut Down")
            time.sleep(0.2)

    def outputs(self) -> list[dict]:
        return self.page.evaluate(OUTPUTS_JS)

    def wait_rendered(self, n_images: int, timeout: float = 60) -> None:
        """Wait until the reopened notebook has drawn its saved outputs (``n_images`` images loaded)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if sum(o["images_loaded"] for o in self.outputs()) >= n_images:
                return
            time.sleep(0.5)
