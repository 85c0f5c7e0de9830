"""Step 3, execute: run a prepared notebook in a fresh sandboxed kernel, cell by cell.

A cell that times out or kills the kernel is recorded and skipped when the notebook is run again
in a new kernel, so the rest of the notebook is still graded. Probes (step 4) run in the same
kernel afterwards through :meth:`Session.run_code`.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
from jupyter_client import AsyncKernelManager
from jupyter_client.kernelspec import KernelSpecManager
from nbclient import NotebookClient
from nbclient.exceptions import CellTimeoutError, DeadKernelError
from nbclient.util import run_sync

from labkit.grader.sandboxed import isolation, sandbox
from labkit.grader.sandboxed.limits import Limits

KERNEL_NAME = "labkit-sandbox"
MAX_ATTEMPTS = 5


def _why(limits, cell) -> str:
    """Where a cell's time limit came from, for the student's message."""
    if dict(limits.measured).get(cell.get("id")) is None:
        return ""
    return f" ({limits.time_factor:g}× the reference solution's time for this cell, at least {limits.cell_floor:g} s)"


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
                outs.append(
                    nbformat.v4.new_output(
                        "stream",
                        name="stderr",
                        text=(f"\n[labkit: output of this cell truncated after {self.output_cap // 1000} kB]\n"),
                    )
                )
            return None
        return super().output(outs, msg, display_id, cell_index)


DEFAULT_ENV = {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}  # when a caller names no lesson env
# uid slots whose lock file this process holds (labkit.grader.backends.uid_slots adds each one it claims): only
# those may start kernels, since a sandbox's cleanup kills every process of its slot's uid
HELD_SLOTS: set = set()
PRESTART = True  # start the worker's next kernel while the current submission is judged (issue 12)
EXTRA_ARGS = ["--HistoryManager.hist_file=:memory:"]  # what nbclient passes a kernel it starts itself


@dataclass
class Sandbox:
    """The folders of one submission's run; each kernel start gets fresh ones (``k<N>/``): a working
    folder holding only the submission, a socket folder, the launcher's config. What the kernel sees
    is :mod:`labkit.grader.sandboxed.sandbox`'s business."""

    root: Path
    uid: int | None
    gid: int | None
    limits: Limits
    mask: list = field(default_factory=list)
    env: dict = field(default_factory=lambda: dict(DEFAULT_ENV))  # the lesson's extra kernel variables
    notebook: tuple | None = None  # (file name, text), written into every fresh working folder
    notes: list = field(default_factory=list)  # for grader.log: how this run's kernels are isolated
    isolation: str = ""  # the measured sentence (labkit.grader.sandboxed.isolation)
    slot: int = 0  # the worker's uid slot (the uid when root; part of the spare's key)
    _n: int = 0
    _spare: object = None  # a kernel manager started before the submission was known

    @classmethod
    def create(
        cls,
        notebook_name: str | None,
        nb_text: str | None,
        limits: Limits,
        slot: int,
        mask: list,
        env: dict | None = None,
    ) -> "Sandbox":
        """The sandbox of one submission. It takes this worker's pre-started kernel when that was
        started for the same limits, slot, mask and environment (it has run nothing; its working
        folder was empty until now)."""
        env = dict(DEFAULT_ENV if env is None else env)
        if os.geteuid() == 0 and slot not in HELD_SLOTS:
            raise RuntimeError(
                f"sandbox uid slot {slot} is not held by this process: its cleanup would kill the kernels of "
                "whichever grader holds it; take one with labkit.grader.backends.uid_slots.slot()"
            )
        sb = _SPARE.pop(_key(limits, slot, mask, env), None)
        _drop_spares(mine=True)  # one made for another lesson is of no use now
        if sb is not None and not sb._spare_alive():
            sb.cleanup(prestart=False)
            sb = None
        if sb is None:
            how = sandbox.check() if limits.sandbox else None  # refuses rather than run a weaker kernel
            root = Path(tempfile.mkdtemp(prefix="labkit-run-"))
            # never root (issue 20): as root, always an unprivileged id of our own (no files, no group)
            uid = gid = limits.base_uid + slot if os.geteuid() == 0 else None
            sb = cls(root, uid, gid, limits, list(mask), env, slot=slot)
            if uid is not None:
                os.chown(root, uid, gid)
                os.chmod(root, 0o711)
            try:  # what such a kernel really gets, measured once per process (refuses if it cannot run)
                sb.isolation = isolation.of(sb, mask)
            except BaseException:
                sb.cleanup(prestart=False)
                raise
            if not how:
                sb.notes.append("sandbox: NONE (--no-sandbox)")
            sb.notes.append(sb.isolation)
        sb.limits = limits  # the timeouts may differ per lesson; the key covers everything else
        if notebook_name is not None:
            sb.notebook = (notebook_name, nb_text)
            if sb._spare is not None:
                sb._write_notebook(sb.workdir)
        return sb

    @property
    def workdir(self) -> Path:
        """The working folder of the current (latest) kernel."""
        return self.root / f"k{self._n}" / "work"

    def kernel_manager(self, env: dict | None = None) -> AsyncKernelManager:
        """A kernel manager for a fresh kernel in fresh folders (the notebook copied in, nothing else).
        ``env``: extra variables for this kernel (default: the sandbox's)."""
        argv, work = self.start_argv([sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"], env)
        k = work.parent
        spec = k / "spec" / KERNEL_NAME
        spec.mkdir(parents=True)
        (spec / "kernel.json").write_text(
            json.dumps({"argv": argv, "display_name": "labkit sandbox", "language": "python"})
        )
        ksm = KernelSpecManager(kernel_dirs=[str(spec.parent)])
        ksm.ensure_native_kernel = False
        return AsyncKernelManager(
            kernel_name=KERNEL_NAME,
            kernel_spec_manager=ksm,
            transport="ipc",
            ip=str(k / "ipc" / "k"),
            connection_file=str(k / "connection-grader.json"),
        )

    def start_argv(self, kernel: list[str], env: dict | None = None) -> tuple[list[str], Path]:
        """Fresh folders ``k<N>/`` and the command line that starts ``kernel`` in them as every kernel
        starts (bwrap, the launcher's limits and uid drop, the scrubbed environment); and its working
        folder. ``kernel`` may name ``{connection_file}``. Also what :mod:`labkit.grader.sandboxed.isolation` runs."""
        self._n += 1
        k = self.root / f"k{self._n}"
        work, ipc = k / "work", k / "ipc"
        for d in (work, ipc):
            d.mkdir(parents=True)
        self._write_notebook(work)
        _seed_matplotlib_cache(work)
        uid, gid = (self.uid, self.gid) if self.uid is not None else (os.getuid(), os.getgid())
        passwd, group = sandbox.identity_files(str(k), uid, gid, str(work))
        if self.uid is not None:
            for p in [k, work, ipc, *work.rglob("*")]:
                os.chown(p, self.uid, self.gid)
        conn = k / "connection-grader.json"  # jupyter_client writes it before the start
        kenv = {
            "PATH": os.path.dirname(sys.executable) + ":/usr/bin:/bin",
            "HOME": str(work),
            "USER": "student",
            "LOGNAME": "student",
            "LANG": "C.UTF-8",
            "MPLBACKEND": "module://matplotlib_inline.backend_inline",
            "MPLCONFIGDIR": str(work / ".cache" / "matplotlib"),
            "IPYTHONDIR": str(work / ".ipython"),
            "JUPYTER_RUNTIME_DIR": str(work / ".jupyter"),
            "PYTHONHASHSEED": "0",
            "PYTHONDONTWRITEBYTECODE": "1",
            "OMP_NUM_THREADS": str(self.limits.threads),
            "MKL_NUM_THREADS": str(self.limits.threads),
            "TMPDIR": "/tmp" if self.limits.sandbox else str(work),
            "PYDEVD_DISABLE_FILE_VALIDATION": "1",
            **(self.env if env is None else env),
        }
        cfg_path = k / "sandbox.json"
        cfg = {
            "workdir": str(work),
            "uid": self.uid,
            "gid": self.gid,
            "connection_file": str(conn),
            "private_connection": str(ipc / "connection.json"),
            "env": kenv,
            "limits": self.limits.rlimits(),
            "sandbox": self.limits.sandbox,
            "passwd": passwd,
            "group": group,
        }
        cfg_path.write_text(json.dumps(cfg))
        os.chmod(cfg_path, 0o600)
        argv = sandbox.launcher_argv(str(cfg_path)) + kernel
        if self.limits.sandbox:
            argv = (
                sandbox.bwrap_argv(cfg, str(cfg_path), [str(work), str(ipc)], self.mask, self.limits.tmp_bytes) + argv
            )
        return argv, work

    def start_kwargs(self, log) -> dict:
        """How a kernel is started: in its folder, output to the log, and none of the grader's variables,
        not even for bwrap (its pid 1 in the sandbox keeps the environment it was started with)."""
        return {
            "cwd": str(self.workdir),
            "stdout": log,
            "stderr": log,
            "env": {"PATH": "/usr/bin:/bin", "LANG": "C.UTF-8"},
        }

    def take_spare(self):
        """The pre-started kernel manager, once (None if there is none)."""
        km, self._spare = self._spare, None
        return km

    def _spare_alive(self) -> bool:
        try:
            return self._spare is not None and bool(run_sync(self._spare.is_alive)())
        except Exception:
            return False

    def _write_notebook(self, work: Path) -> None:
        if self.notebook is None:
            return
        path = work / self.notebook[0]
        path.write_text(self.notebook[1], encoding="utf-8")
        if self.uid is not None:
            os.chown(path, self.uid, self.gid)

    def kill_leftovers(self) -> None:
        """Kill every process still running as this run's uid (fork bombs, daemons, a ``setsid`` child)
        and wait until none is left. Inside bwrap they die with the kernel's PID namespace anyway, but
        not at once; without it (``--no-sandbox``, Gradescope's fallback) this is what ends them."""
        if self.uid is None:
            return
        deadline = time.monotonic() + 60
        while True:
            pids = [int(p) for p in os.listdir("/proc") if p.isdigit() and _owner(p) == self.uid]
            if not pids:
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"processes of uid {self.uid} survived SIGKILL for 60 s: {pids[:10]}")
            for pid in pids:
                try:
                    os.kill(pid, 9)
                except ProcessLookupError:
                    pass
            time.sleep(0.02)

    def cleanup(self, prestart: bool = True) -> None:
        """Kill what is left, delete the folders; then (``prestart``) launch this worker's next kernel
        in a brand-new sandbox, which boots while the caller judges and records this submission."""
        km = self.take_spare()
        if km is not None:
            _shutdown(km)
        self.kill_leftovers()
        shutil.rmtree(self.root, ignore_errors=True)
        if not self.limits.sandbox and self.uid is not None:
            sweep_files(self.uid)  # without a private /tmp, what it left in the shared ones goes too
        if prestart and PRESTART and self.limits.sandbox and self.notebook is not None:
            _prestart(self)


_SPARE: dict = {}  # key -> the Sandbox whose kernel is booting or idle (at most one per thread)


def _key(limits: Limits, slot: int, mask, env: dict) -> tuple:
    """Who may take a spare: the same thread (its kernel manager is not shared across threads, as a
    Dask worker's jobs run in threads), slot, limits, mask and kernel environment."""
    return (
        threading.get_ident(),
        json.dumps(
            [
                limits.rlimits(),
                limits.threads,
                limits.sandbox,
                limits.tmp_bytes,
                limits.base_uid,
                slot,
                sorted(map(str, mask)),
                sorted(env.items()),
            ]
        ),
    )


def _prestart(done: Sandbox) -> None:
    """A fresh sandbox (new folders, an empty working folder) with its kernel launched, for the next
    submission of the same kind; it waits in ``_SPARE`` until :meth:`Sandbox.create` takes it."""
    slot, sb = done.slot, None
    try:
        sb = Sandbox.create(None, None, done.limits, slot, done.mask, done.env)
        km = sb.kernel_manager()
        with open(sb.root / "kernel.log", "ab") as log:
            run_sync(km.start_kernel)(extra_arguments=list(EXTRA_ARGS), **sb.start_kwargs(log))
        sb._spare = km
        _SPARE[_key(sb.limits, slot, sb.mask, sb.env)] = sb
    except Exception:  # no spare: the next submission starts its own kernel
        if sb is not None:
            sb.cleanup(prestart=False)


def _drop_spares(mine: bool = False) -> None:
    """Shut down the spare kernels (``mine``: only this thread's)."""
    for key in [k for k in list(_SPARE) if not mine or k[0] == threading.get_ident()]:
        sb = _SPARE.pop(key, None)
        if sb is not None:
            sb.cleanup(prestart=False)


def _shutdown(km) -> None:
    try:
        run_sync(km.shutdown_kernel)(now=True)
    except Exception:
        pass


atexit.register(_drop_spares)


def _owner(pid: str) -> int | None:
    try:
        return os.stat(f"/proc/{pid}").st_uid
    except OSError:
        return None


SHARED_WRITABLE = ("/tmp", "/var/tmp", "/dev/shm", "/run/lock", "/dev/mqueue")


def sweep_files(uid: int) -> None:
    """Delete what ``uid`` (a slot's, no groups) created in the machine's world-writable folders. Only
    folders it can pass through are searched: below any other it can have written nothing."""
    for top in SHARED_WRITABLE:
        for here, dirs, files in os.walk(top):
            for name in list(dirs) + files:
                p = os.path.join(here, name)
                try:
                    st = os.lstat(p)
                except OSError:
                    continue
                if st.st_uid == uid:
                    if name in dirs:
                        dirs.remove(name)
                    if os.path.isdir(p) and not os.path.islink(p):
                        shutil.rmtree(p, ignore_errors=True)
                    else:
                        try:
                            os.unlink(p)
                        except OSError:
                            pass
                elif name in dirs and not st.st_mode & 0o001:
                    dirs.remove(name)  # it cannot even pass through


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


class Session:
    """One kernel that has run the notebook's cells (skipping known-bad ones)."""

    def __init__(self, nb, sandbox: Sandbox, limits: Limits):
        self.nb, self.sandbox, self.limits = nb, sandbox, limits
        self.client = None
        self.skip: dict[int, str] = {}  # cell -> why this graded run leaves it out (skipping.py)
        self.seconds: dict = {}  # "start" and cell index -> wall seconds of the last run (grader.log's profile)

    def _start(self, nb):
        km = self.sandbox.take_spare()  # the worker's pre-started kernel, on the first start only
        started = km is not None
        km = km or self.sandbox.kernel_manager()
        self.client = CappedClient(
            nb,
            km=km,
            timeout=self.limits.cell_timeout,
            allow_errors=True,
            interrupt_on_timeout=False,
            startup_timeout=60,
            record_timing=False,
            resources={"metadata": {"path": str(self.sandbox.workdir)}},
            shutdown_kernel="immediate",
        )  # graceful waits seconds; we kill leftovers anyway
        self.client.output_cap = self.limits.output_bytes
        log_path = self.sandbox.root / "kernel.log"
        if not started:
            with open(log_path, "ab") as log:  # kernel stdout/stderr: diagnostics only
                self.client.start_new_kernel(**self.sandbox.start_kwargs(log))
        try:
            self.client.start_new_kernel_client()
        except RuntimeError as exc:
            tail = log_path.read_text(errors="replace")[-2000:] if log_path.exists() else ""
            raise RuntimeError(f"{exc}; kernel log:\n{tail}") from None

    def run_notebook(self, bad: dict[int, str]) -> tuple[object, dict[int, str]]:
        """Run every code cell not in ``bad``; returns ``(executed nb, bad)``, growing ``bad`` and
        retrying in a new kernel when a cell times out or kills the kernel."""
        runs = [c.get("id") for i, c in enumerate(self.nb.cells) if c.cell_type == "code" and i not in self.skip]
        notebook_limit = self.limits.notebook_limit(runs)
        deadline = time.monotonic() + notebook_limit
        for _attempt in range(MAX_ATTEMPTS):
            nb = nbformat.from_dict(json.loads(json.dumps(self.nb)))
            self.stop()
            started = time.monotonic()
            self._start(nb)
            self.seconds = {"start": time.monotonic() - started}
            failed = None
            for i, cell in enumerate(nb.cells):
                if cell.cell_type != "code":
                    continue
                if i in bad:
                    cell.outputs = [_notice(f"[labkit: not run — {bad[i]}]")]
                    continue
                if i in self.skip:
                    cell.outputs = [_notice(f"[labkit: {self.skip[i]}]")]
                    continue
                if time.monotonic() > deadline:
                    bad[i] = f"not run: the notebook's total time limit ({notebook_limit:.0f} s) was reached"
                    cell.outputs = [_notice(f"[labkit: {bad[i]}]")]
                    continue
                began = time.monotonic()
                limit = math.ceil(self.limits.cell_limit(cell.get("id")))  # nbclient's timeout is whole seconds
                self.client.timeout = limit
                try:
                    self.client.execute_cell(cell, i)
                    self.seconds[i] = time.monotonic() - began
                except CellTimeoutError:
                    failed = (i, f"this cell ran longer than the {limit:.0f} s limit per cell{_why(self.limits, cell)}")
                except DeadKernelError:
                    failed = (i, f"this cell stopped the kernel ({self.exit_reason()})")
                if failed:
                    break
            if failed is None:
                return self._marked(nb), bad
            bad[failed[0]] = failed[1]
        return self._marked(nb), bad

    def _marked(self, nb):
        """Without the sandbox, the feedback page says so above the outputs of the first code cell it
        shows (setup and parameters cells are hidden there)."""
        if not self.limits.sandbox:
            code = [c for c in nb.cells if c.cell_type == "code"]
            shown = [c for c in code if not {"remove-cell", "remove-output"} & set(c.metadata.get("tags", []))]
            first = (shown or code or [None])[0]
            if first is not None:
                first.outputs.insert(
                    0,
                    _notice(
                        "[labkit: graded WITHOUT a sandbox (--no-sandbox): this kernel "
                        "was not isolated from the grading machine; "
                        f"{self.sandbox.isolation}]"
                    ),
                )
        return nb

    def run_code(self, code: str, timeout: float, output_cap: int) -> tuple[str, str, list]:
        """Execute probe code in the live kernel: ``("ok"|"timeout"|"dead", detail, outputs)``."""
        cell = nbformat.v4.new_code_cell(code)
        idx = len(self.client.nb.cells)
        self.client.nb.cells.append(cell)
        old = self.client.timeout, self.client.output_cap
        self.client.timeout, self.client.output_cap = timeout, output_cap
        try:  # store_history=False: the probe's source never enters In/_ih or the history
            self.client.execute_cell(cell, idx, store_history=False)
            return "ok", "", cell.outputs
        except CellTimeoutError:  # the outputs that came before: a batch of probes keeps what finished
            return "timeout", f"ran longer than {timeout:.0f} s", list(cell.outputs)
        except DeadKernelError:
            return "dead", self.exit_reason(), list(cell.outputs)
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
        if code is not None and code > 128 and self.limits.sandbox:
            code = 128 - code  # bwrap exits 128 + N when its command died of signal N
        return describe_exit(code, self.limits)

    def stop(self) -> None:
        had = self.client is not None
        if had:
            try:
                self.client._cleanup_kernel()
            except Exception:
                pass
            self.client = None
        if had or not self.limits.sandbox:  # not before the first start: it may be the pre-started kernel
            self.sandbox.kill_leftovers()  # and wait: a dying fork bomb still counts against RLIMIT_NPROC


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
