"""The kernel's sandbox: bubblewrap (``bwrap``) around a small launcher.

Grader side, :func:`bwrap_argv` builds the command jupyter_client starts for a kernel::

    bwrap [namespaces] [binds of ALLOWLIST] [the run's folders] -- python -I -S sandbox.py CONFIG -- KERNEL...

* fresh PID, network, IPC, UTS and (where possible) cgroup namespaces: the kernel sees only its own
  processes in its own ``/proc``, has only a loopback interface (ZMQ runs over unix sockets in a
  folder of its own), and dies with its parent (``--die-with-parent``);
* a mount namespace whose root is an empty tmpfs holding only the host paths of :func:`allowlist`,
  read-only (the Python prefix(es), site-packages and the paths its .pth files add, labkit's own
  package folder, the system libraries, a few binaries, ``/etc`` pieces, fonts and EGL vendor files),
  the kernel's own writable working folder and socket folder, a private size-limited ``/tmp`` and
  ``/dev/shm``, a minimal ``/dev`` (plus GPU devices where present) and a synthesized
  ``/etc/passwd``. Nothing else of the host exists in there: no course folder, no other clone or
  submission, no home folder, no ``.git``.

As root, bwrap runs privileged without a user namespace, keeping only CAP_SETUID/CAP_SETGID for the
launcher, which drops to the run's own uid (61000 + worker slot), so that uid is real on the host
(files it writes, processes it leaves behind). Without root, bwrap makes an unprivileged user
namespace (the instructor's uid, mapped to itself), so a non-root instructor gets the same mounts and
namespaces, without a uid of its own.

Kernel side, :func:`main` (standard library only, started with ``-I -S`` so nothing from the
environment or site-packages runs first): resource limits, the drop to the uid, a private copy of
the connection file, a scrubbed environment, the working folder, then ``exec`` of the kernel. With
``--no-sandbox`` the same launcher runs on the host without bwrap (limits, uid, environment only).
"""

from __future__ import annotations

import functools
import glob
import json
import os
import resource
import shutil
import subprocess
import sys

HERE = os.path.abspath(__file__)
LABKIT = os.path.dirname(os.path.dirname(os.path.dirname(HERE)))  # labkit/grader/sandboxed/ -> labkit/
HOW_TO_GET_IT = (
    "install bubblewrap (Debian/Ubuntu: apt-get install bubblewrap; Fedora: dnf install bubblewrap), "
    "or grade inside a container that allows it (docs/isolation.md); or pass --no-sandbox "
    "to grade without isolation (recorded in grader.log and on every feedback page)"
)
SYSTEM_PREFIXES = {"/", "/usr", "/usr/local"}  # never bound whole: only their Python parts are
BINARIES = ["sh", "dash", "bash", "env", "ls", "cat", "uname"]  # what `!ls`, os.system, platform use
ETC = ["ld.so.cache", "ld.so.conf", "ld.so.conf.d", "alternatives", "fonts", "glvnd", "localtime"]
SHARE = ["fonts", "glvnd", "drirc.d", "zoneinfo", "egl"]  # matplotlib, EGL/Mesa, time zones
SYS = ["/sys/devices/system/cpu"]  # CPU topology: torch's cpuinfo and BLAS read it (errors without)


class Unavailable(RuntimeError):
    """No isolation can be had here; the message names what is missing and how to get it."""


# ------------------------------------------------------------------------------ grader side
@functools.lru_cache(maxsize=1)
def _python_facts() -> dict:
    """What a fresh interpreter of this Python sees (as the kernel will: no PYTHONPATH, no cwd entry,
    not the grader's own sys.path, which pytest or an IDE may have extended)."""
    code = (
        "import importlib.util, json, sys, sysconfig\n"
        "maps = [v for n, m in list(sys.modules.items()) if n.startswith('__editable__')\n"
        "        for v in list(getattr(m, 'MAPPING', {}).values())]\n"
        "spec = importlib.util.find_spec('labkit')\n"  # found, not imported: the kernel's labkit
        "found = (list(spec.submodule_search_locations or []) or [spec.origin]) if spec else []\n"
        "print(json.dumps({'path': sys.path, 'prefixes': [sys.prefix, sys.base_prefix, sys.exec_prefix,\n"
        "    sys.base_exec_prefix], 'maps': maps, 'kernel_labkit': found[0] if found else None,\n"
        "    'lib': [sysconfig.get_config_var('LIBDIR') or '', sysconfig.get_config_var('LDLIBRARY') or '']}))\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    out = subprocess.run([sys.executable, "-c", code], cwd="/", env=env, capture_output=True, text=True, timeout=60)
    if out.returncode != 0:
        raise Unavailable(f"could not inspect this Python ({out.stderr.strip()[-300:]})")
    facts = json.loads(out.stdout.splitlines()[-1])
    facts["labkit"] = [LABKIT]  # this labkit: the one the grader runs
    return facts


def _is_course(path: str) -> bool:
    """A folder that holds a course or a repository (old-style develop installs put it on sys.path)."""
    return any(os.path.exists(os.path.join(path, d)) for d in ("solutions", ".git", "tests"))


@functools.lru_cache(maxsize=1)
def allowlist() -> tuple[str, ...]:
    """The host paths bound read-only into every kernel's sandbox, at the same place (sorted, no
    path inside another). See the module docstring and docs/isolation.md."""
    facts = _python_facts()
    want = set()
    for p in facts["prefixes"]:
        real = os.path.realpath(p)
        if real not in SYSTEM_PREFIXES and not _is_course(real):
            want.add(real)
    for p in facts["path"] + facts["maps"] + facts["labkit"]:  # stdlib, site-packages, .pth paths, labkit
        real = os.path.realpath(p) if os.path.isabs(p) else ""
        if real and os.path.exists(real) and real not in SYSTEM_PREFIXES and not _is_course(real):
            want.add(real)
    exe = [os.path.realpath(sys.executable), os.path.realpath(os.path.join(*facts["lib"]))]
    want |= {p for p in exe + [os.path.abspath(sys.executable)] if os.path.isfile(p)}  # the name the kernel runs too
    want |= {
        p
        for p in glob.glob("/usr/lib/*-linux-gnu*") + ["/usr/lib64", "/usr/lib32", "/usr/lib/locale"]
        if os.path.isdir(p)
    }
    for top in ("/lib", "/lib64", "/lib32", "/bin", "/sbin"):  # not merged-/usr: the real folders
        if os.path.isdir(top) and not os.path.islink(top):
            want |= {
                p
                for p in glob.glob(f"{top}/*-linux-gnu*") + ([top] if top.startswith("/lib6") else [])
                if os.path.isdir(p)
            }
    for name in BINARIES:
        for d in ("/usr/bin", "/bin"):
            if os.path.exists(os.path.join(d, name)):
                want.add(os.path.join(d, name))
                break
    want |= {
        p
        for p in ("/usr/sbin/ldconfig", "/usr/sbin/ldconfig.real", "/sbin/ldconfig")
        if os.path.isfile(p) and not os.path.islink(os.path.dirname(p))
    }  # ctypes.util.find_library runs ldconfig -p
    want |= {p for p in [f"/etc/{e}" for e in ETC] + [f"/usr/share/{s}" for s in SHARE] + SYS if os.path.exists(p)}
    keep = []
    for p in sorted(want):
        if not any(p.startswith(k.rstrip("/") + "/") for k in keep):
            keep.append(p)
    return tuple(keep)


def _merged_usr_links() -> list[str]:
    args = []
    for top in ("/lib", "/lib64", "/lib32", "/bin", "/sbin"):
        if os.path.islink(top):
            args += ["--symlink", os.readlink(top), top]
    return args


def _devices() -> list[str]:
    """GPU devices, so EGL/CUDA work where the host has them (``/dev/dri``, NVIDIA's nodes)."""
    args = []
    for dev in sorted(glob.glob("/dev/dri") + glob.glob("/dev/nvidia*")):
        args += ["--dev-bind", dev, dev]
    return args


def bwrap_argv(cfg: dict, cfg_path: str, binds: list[str], masks: list[str], tmp_bytes: int) -> list[str]:
    """The bwrap command line for one kernel start. ``binds``: the run's own writable folders;
    ``cfg``: the launcher's config (read for uid, connection file)."""
    bwrap = shutil.which("bwrap")
    if bwrap is None:
        raise Unavailable(f"bubblewrap (bwrap) is not installed: {HOW_TO_GET_IT}")
    args = [
        bwrap,
        "--die-with-parent",
        "--new-session",
        "--unshare-pid",
        "--unshare-net",
        "--unshare-ipc",
        "--unshare-uts",
        "--unshare-cgroup-try",
        "--hostname",
        "labkit",
    ]
    if os.geteuid() == 0:  # privileged bwrap; the launcher drops to the run's uid
        args += ["--cap-drop", "ALL", "--cap-add", "CAP_SETUID", "--cap-add", "CAP_SETGID"]
    else:
        args += ["--unshare-user", "--disable-userns"]
    # bwrap would make missing parents 0700 root, which the kernel's uid could not pass through
    for d in sorted({a for p in allowlist() for a in _ancestors(p) if not a.startswith("/tmp/")}):
        args += ["--perms", "0755", "--dir", d]
    in_tmp = [p for p in allowlist() if p.startswith("/tmp/")]  # e.g. a venv in /tmp: bound over the private /tmp
    for p in allowlist():
        if p not in in_tmp:
            args += ["--ro-bind", p, p]
    args += _merged_usr_links()
    args += ["--proc", "/proc", "--dev", "/dev"] + _devices()
    args += [
        "--perms",
        "1777",
        "--size",
        str(tmp_bytes),
        "--tmpfs",
        "/tmp",
        "--perms",
        "1777",
        "--size",
        str(tmp_bytes),
        "--tmpfs",
        "/dev/shm",
    ]
    for d in sorted({a for p in in_tmp for a in _ancestors(p) if a.startswith("/tmp/")}):
        args += ["--perms", "0755", "--dir", d]
    for p in in_tmp:
        args += ["--ro-bind", p, p]
    parents = sorted({a for p in binds + [cfg_path] for a in _ancestors(p) if a.startswith("/tmp/")})
    for d in parents:
        args += ["--perms", "0755", "--dir", d]
    for p in binds:
        args += ["--bind", p, p]
    args += [
        "--ro-bind",
        cfg_path,
        cfg_path,
        "--ro-bind",
        cfg["connection_file"],
        cfg["connection_file"],
        "--ro-bind",
        cfg["passwd"],
        "/etc/passwd",
        "--ro-bind",
        cfg["group"],
        "/etc/group",
    ]
    for m in masks:  # defence in depth: an instructor path inside a bound tree is covered
        if os.path.exists(m) and any(m == a or m.startswith(a.rstrip("/") + "/") for a in allowlist()):
            args += ["--tmpfs", m, "--remount-ro", m]
    return args + ["--chdir", cfg["workdir"], "--"]


def _ancestors(path: str) -> list[str]:
    out, p = [], os.path.dirname(path)
    while p not in ("/", ""):
        out.append(p)
        p = os.path.dirname(p)
    return out


def launcher_argv(cfg_path: str) -> list[str]:
    """This file run as a script in isolated mode: no site, no environment, nothing imported from labkit."""
    return [sys.executable, "-I", "-S", HERE, cfg_path, "--"]


def identity_files(folder: str, uid: int, gid: int, home: str) -> tuple[str, str]:
    """A passwd/group pair naming only root and the sandbox user (getpass, torch, ~ expansion)."""
    passwd, group = os.path.join(folder, "passwd"), os.path.join(folder, "group")
    with open(passwd, "w") as f:
        f.write(
            f"root:x:0:0:root:/nonexistent:/usr/sbin/nologin\nstudent:x:{uid}:{gid}:labkit sandbox:{home}:/bin/sh\n"
        )
    with open(group, "w") as f:
        f.write(f"root:x:0:\nstudent:x:{gid}:\n")
    for p in (passwd, group):
        os.chmod(p, 0o644)
    return passwd, group


@functools.lru_cache(maxsize=1)
def check() -> str:
    """Start a throwaway sandbox with this Python in it; raise :class:`Unavailable` (saying what is
    missing and how to get it) unless that works. Returns what isolation this run gets, in words."""
    import tempfile

    bwrap = shutil.which("bwrap")
    if bwrap is None:
        raise Unavailable(f"no sandbox for the students' kernels: bubblewrap (bwrap) is not installed; {HOW_TO_GET_IT}")
    version = subprocess.run([bwrap, "--version"], capture_output=True, text=True).stdout.strip() or "bwrap"
    with tempfile.TemporaryDirectory(prefix="labkit-check-") as d:
        os.chmod(d, 0o755)
        conn = os.path.join(d, "conn")
        open(conn, "w").close()
        passwd, group = identity_files(d, os.getuid(), os.getgid(), d)
        cfg = {"workdir": d, "connection_file": conn, "passwd": passwd, "group": group}
        argv = bwrap_argv(cfg, conn, [d], [], 2**20) + [sys.executable, "-I", "-S", "-c", "import json, resource"]
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        hint = (
            "user namespaces may be disabled (sysctl user.max_user_namespaces, kernel.unprivileged_userns_clone, "
            "or AppArmor's kernel.apparmor_restrict_unprivileged_userns on Ubuntu), or, in a container, "
            "bwrap needs --cap-add SYS_ADMIN --security-opt seccomp=unconfined --security-opt apparmor=unconfined"
        )
        raise Unavailable(
            f"no sandbox for the students' kernels: {version} is installed but cannot start one "
            f"({proc.stderr.strip()[-400:] or f'exit {proc.returncode}'}); {hint}; or pass --no-sandbox "
            "to grade without isolation (recorded in grader.log and on every feedback page)"
        )
    who = "each kernel as uid base+slot" if os.geteuid() == 0 else f"the instructor's uid {os.getuid()} (not root)"
    return f"{version}: own mount/PID/network namespaces, {who}"


# ------------------------------------------------------------------------------ kernel side
def limit(lim: dict) -> None:
    for name, key in (
        ("RLIMIT_AS", "memory_bytes"),
        ("RLIMIT_CPU", "cpu_seconds"),
        ("RLIMIT_NPROC", "processes"),
        ("RLIMIT_FSIZE", "file_bytes"),
        ("RLIMIT_NOFILE", "open_files"),
    ):
        if lim.get(key):
            value = int(lim[key])
            hard = value + 5 if name == "RLIMIT_CPU" else value  # SIGXCPU first, SIGKILL 5 s later
            resource.setrlimit(getattr(resource, name), (value, hard))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def drop(uid, gid) -> None:
    if uid is None or os.geteuid() != 0:
        return
    os.setgroups([])
    os.setgid(gid)
    os.setuid(uid)
    if os.geteuid() == 0 or os.getuid() == 0:
        raise RuntimeError("could not drop root")


def main(argv: list[str]) -> None:
    cfg_path, sep, *kernel = argv
    assert sep == "--", "usage: sandbox CONFIG -- ARGV..."
    with open(cfg_path) as f:
        cfg = json.load(f)
    with open(cfg["connection_file"], "rb") as f:  # 0600 for the grader: read it before the drop
        connection = f.read()
    if not cfg.get("sandbox", True) and os.getpid() != os.getsid(0):
        os.setsid()  # bwrap's --new-session otherwise
    limit(cfg["limits"])
    drop(cfg.get("uid"), cfg.get("gid"))
    if os.geteuid() == 0 or os.getuid() == 0:  # never root (issue 20), whatever the grader asked
        raise RuntimeError("refusing to start a kernel as root")
    os.umask(0o077)
    private = cfg["private_connection"]
    with open(private, "wb") as f:
        f.write(connection)
    kernel = [private if a == "{connection_file}" or a == cfg["connection_file"] else a for a in kernel]
    os.chdir(cfg["workdir"])
    env = dict(cfg["env"])
    if not cfg.get("sandbox", True) and "JPY_PARENT_PID" in os.environ:
        env["JPY_PARENT_PID"] = os.environ["JPY_PARENT_PID"]  # in a PID namespace its parent is pid 1: no poller
    os.execve(kernel[0], kernel, env)


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except Exception as exc:  # the grader reads this from the kernel's stderr
        print(f"labkit sandbox failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        os._exit(70)
