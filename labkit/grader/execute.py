"""Step 3, execute: run a prepared notebook in a fresh sandboxed kernel, cell by cell.

A cell that times out or kills the kernel is recorded and skipped when the notebook is run again
in a new kernel, so the rest of the notebook is still graded. Probes (step 4) run in the same
kernel afterwards through :meth:`Session.run_code`.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
from jupyter_client import AsyncKernelManager
from jupyter_client.kernelspec import KernelSpecManager
from nbclient import NotebookClient
from nbclient.exceptions import CellTimeoutError, DeadKernelError

from labkit.grader.limits import Limits

KERNEL_NAME = "labkit-sandbox"
MAX_ATTEMPTS = 5


class CappedClient(NotebookClient):
    """nbclient that keeps at most ``output_cap`` bytes of output per cell (printing 100 MB is legal
    Python; storing it is not our job)."""

    output_cap = 200_000

    def output(self, outs, msg, display_id, cell_index):
        sizes = self.__dict__.setdefault("_labkit_sizes", {})
        size = sizes.get(cell_index, 0)
        content = msg.get("content", {})
        n = len(json.dumps(content.get("data", content.get("text", "")), default=str))
        sizes[cell_index] = size + n
        if size + n > self.output_cap:
            if size <= self.output_cap:
                outs.append(nbformat.v4.new_output("stream", name="stderr", text=(
                    f"\n[labkit: output of this cell truncated after {self.output_cap // 1000} kB]\n")))
            return None
        return super().output(outs, msg, display_id, cell_index)


@dataclass
class Sandbox:
    """The folders of one submission's run. ``workdir`` holds only the submission."""

    root: Path
    uid: int | None
    gid: int | None
    limits: Limits
    mask: list = field(default_factory=list)

    @classmethod
    def create(cls, notebook_name: str, nb_text: str, limits: Limits, slot: int, mask: list) -> "Sandbox":
        root = Path(tempfile.mkdtemp(prefix="labkit-run-"))
        uid = gid = None
        if os.geteuid() == 0:
            uid = gid = limits.base_uid + slot  # an unprivileged id of our own: no files, no group
        sb = cls(root, uid, gid, limits, mask)
        for d in (sb.workdir, sb.rundir, sb.channel_dir, sb.ipcdir):
            d.mkdir(parents=True)
        (sb.workdir / notebook_name).write_text(nb_text, encoding="utf-8")
        _seed_matplotlib_cache(sb.workdir)
        if uid is not None:
            for d in (sb.root, sb.workdir, sb.rundir, sb.channel_dir, sb.ipcdir):
                os.chown(d, uid, gid)
            for p in sb.workdir.rglob("*"):
                os.chown(p, uid, gid)
            os.chmod(sb.root, 0o711)
        return sb

    workdir = property(lambda s: s.root / "work")
    rundir = property(lambda s: s.root / "run")
    channel_dir = property(lambda s: s.root / "run" / "channel")
    ipcdir = property(lambda s: s.root / "run" / "ipc")

    def kernel_manager(self) -> AsyncKernelManager:
        spec = self.root / "spec" / KERNEL_NAME
        spec.mkdir(parents=True, exist_ok=True)
        cfg_path = self.root / "spec" / "sandbox.json"
        self._n = getattr(self, "_n", 0) + 1  # fresh names per kernel: a killed kernel leaves its sockets
        conn = self.root / f"connection-grader-{self._n}.json"
        env = {"PATH": os.path.dirname(sys.executable) + ":/usr/bin:/bin", "HOME": str(self.workdir),
               "LANG": "C.UTF-8", "MPLBACKEND": "module://matplotlib_inline.backend_inline",
               "MPLCONFIGDIR": str(self.workdir / ".cache" / "matplotlib"), "MUJOCO_GL": "egl",
               "PYOPENGL_PLATFORM": "egl", "IPYTHONDIR": str(self.workdir / ".ipython"),
               "JUPYTER_RUNTIME_DIR": str(self.workdir / ".jupyter"), "PYTHONHASHSEED": "0",
               "OMP_NUM_THREADS": str(self.limits.threads), "MKL_NUM_THREADS": str(self.limits.threads),
               "TMPDIR": str(self.workdir), "PYDEVD_DISABLE_FILE_VALIDATION": "1"}
        cfg = {"rundir": str(self.rundir), "workdir": str(self.workdir), "uid": self.uid, "gid": self.gid,
               "connection_file": str(conn), "env": env, "limits": self.limits.rlimits(),
               "mask": [str(p) for p in self.mask], "hide_roots": ["/root"] if os.geteuid() == 0 else [],
               "keep": _python_paths(), "no_network": self.limits.no_network}
        cfg_path.write_text(json.dumps(cfg))
        argv = [sys.executable, "-m", "labkit.grader.sandbox", str(cfg_path), "--",
                sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
        (spec / "kernel.json").write_text(json.dumps({"argv": argv, "display_name": "labkit sandbox",
                                                       "language": "python"}))
        ksm = KernelSpecManager(kernel_dirs=[str(self.root / "spec")])
        ksm.ensure_native_kernel = False
        return AsyncKernelManager(kernel_name=KERNEL_NAME, kernel_spec_manager=ksm, transport="ipc",
                             ip=str(self.ipcdir / f"k{self._n}"), connection_file=str(conn))

    def kill_leftovers(self) -> None:
        """Kill every process still running as this run's uid (fork bombs, daemons)."""
        if self.uid is None:
            return
        for _ in range(3):
            pids = [int(p) for p in os.listdir("/proc") if p.isdigit() and _owner(p) == self.uid]
            if not pids:
                return
            for pid in pids:
                try:
                    os.kill(pid, 9)
                except ProcessLookupError:
                    pass
            time.sleep(0.05)

    def cleanup(self) -> None:
        self.kill_leftovers()
        shutil.rmtree(self.root, ignore_errors=True)


def _owner(pid: str) -> int | None:
    try:
        return os.stat(f"/proc/{pid}").st_uid
    except OSError:
        return None


def _python_paths() -> list[str]:
    import labkit

    paths = {sys.prefix, sys.base_prefix, os.path.dirname(os.path.dirname(os.path.abspath(labkit.__file__))),
             os.path.dirname(os.path.realpath(sys.executable))}
    return sorted(paths)


def _seed_matplotlib_cache(workdir: Path) -> None:
    """Copy the grader's matplotlib font cache so each kernel doesn't rebuild it (~seconds)."""
    try:
        import matplotlib

        src = Path(matplotlib.get_cachedir())
    except Exception:
        return
    dst = workdir / ".cache" / "matplotlib"
    dst.mkdir(parents=True, exist_ok=True)
    for f in src.glob("fontlist-*.json"):
        shutil.copy(f, dst / f.name)


@dataclass
class CellProblem:
    index: int
    problem: str


class Session:
    """One kernel that has run the notebook's cells (skipping known-bad ones)."""

    def __init__(self, nb, sandbox: Sandbox, limits: Limits):
        self.nb, self.sandbox, self.limits = nb, sandbox, limits
        self.client = None

    def _start(self, nb):
        km = self.sandbox.kernel_manager()
        self.client = CappedClient(nb, km=km, timeout=self.limits.cell_timeout, allow_errors=True,
                                   interrupt_on_timeout=False, startup_timeout=60, record_timing=False,
                                   resources={"metadata": {"path": str(self.sandbox.workdir)}},
                                   shutdown_kernel="immediate")  # graceful waits seconds; we kill leftovers anyway
        self.client.output_cap = self.limits.output_bytes
        log_path = self.sandbox.root / "kernel.log"
        with open(log_path, "ab") as log:  # kernel stdout/stderr: diagnostics only
            self.client.start_new_kernel(cwd=str(self.sandbox.workdir), stdout=log, stderr=log)
        try:
            self.client.start_new_kernel_client()
        except RuntimeError as exc:
            tail = log_path.read_text(errors="replace")[-2000:]
            raise RuntimeError(f"{exc}; kernel log:\n{tail}") from None

    def run_notebook(self, bad: dict[int, str]) -> tuple[object, dict[int, str]]:
        """Run every code cell not in ``bad``; returns ``(executed nb, bad)``, growing ``bad`` and
        retrying in a new kernel when a cell times out or kills the kernel."""
        deadline = time.monotonic() + self.limits.notebook_timeout
        for _attempt in range(MAX_ATTEMPTS):
            nb = nbformat.from_dict(json.loads(json.dumps(self.nb)))
            self.stop()
            self._start(nb)
            failed = None
            for i, cell in enumerate(nb.cells):
                if cell.cell_type != "code":
                    continue
                if i in bad:
                    cell.outputs = [_notice(f"[labkit: not run — {bad[i]}]")]
                    continue
                if time.monotonic() > deadline:
                    bad[i] = f"not run: the notebook's total time limit ({self.limits.notebook_timeout:.0f} s) was reached"
                    cell.outputs = [_notice(f"[labkit: {bad[i]}]")]
                    continue
                try:
                    self.client.execute_cell(cell, i)
                except CellTimeoutError:
                    failed = (i, f"this cell ran longer than the {self.limits.cell_timeout:.0f} s limit per cell")
                except DeadKernelError:
                    failed = (i, f"this cell stopped the kernel ({self.exit_reason()})")
                if failed:
                    break
            if failed is None:
                return nb, bad
            bad[failed[0]] = failed[1]
        return nb, bad

    def run_code(self, code: str, timeout: float, output_cap: int) -> tuple[str, str, list]:
        """Execute probe code in the live kernel: ``("ok"|"timeout"|"dead", detail, outputs)``."""
        cell = nbformat.v4.new_code_cell(code)
        idx = len(self.client.nb.cells)
        self.client.nb.cells.append(cell)
        old = self.client.timeout, self.client.output_cap
        self.client.timeout, self.client.output_cap = timeout, output_cap
        try:
            self.client.execute_cell(cell, idx)
            return "ok", "", cell.outputs
        except CellTimeoutError:
            return "timeout", f"ran longer than {timeout:.0f} s", []
        except DeadKernelError:
            return "dead", self.exit_reason(), []
        finally:
            self.client.timeout, self.client.output_cap = old
            self.client.nb.cells.pop()
            self.client.__dict__.get("_labkit_sizes", {}).pop(idx, None)

    def exit_reason(self) -> str:
        try:
            proc = self.client.km.provisioner.process
            code = proc.wait(timeout=2) if proc is not None else None
        except Exception:
            code = None
        return describe_exit(code, self.limits)

    def stop(self) -> None:
        if self.client is not None:
            try:
                self.client._cleanup_kernel()
            except Exception:
                pass
            self.client = None
        self.sandbox.kill_leftovers()


def describe_exit(code, limits: Limits) -> str:
    if code is None:
        return "the kernel stopped responding"
    if code == -9:
        return "killed: memory, CPU-time or process limit reached, or os.kill(..., 9)"
    if code == -11:
        return "segmentation fault"
    if code == -24 or code == -25:
        return f"CPU-time or file-size limit reached (signal {-code})"
    if code < 0:
        return f"killed by signal {-code}"
    return f"the kernel exited with code {code} (sys.exit/os._exit in a cell?)"


def _notice(text: str):
    return nbformat.v4.new_output("stream", name="stderr", text=text + "\n")
