"""The kernel launcher: ``python -m labkit.grader.sandbox CONFIG.json -- KERNEL ARGV...``.

Runs as the grader's user, prepares the jail, then ``exec``s the kernel in place (same pid, so
jupyter_client can signal and kill it). What it does, in order:

1. as root: new mount and network namespaces (``unshare``); instructor paths (solutions/,
   tests/autograder/, the output folder) are covered by empty read-only tmpfs mounts; ``/root`` is
   replaced by an empty tmpfs with only the Python installation bound back in; the network
   namespace has no interfaces up, so nothing outside can be reached (ZMQ runs over unix sockets);
2. resource limits: address space, CPU seconds, processes, file size, open files, no core dumps;
3. as root: drop to the run's unprivileged uid/gid (no supplementary groups);
4. a scrubbed environment and the submission's temp folder as working directory.

Without root, steps 1 and 3 are skipped (see README "What is isolated").
"""
from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
import resource
import shutil
import sys

CLONE_NEWNS, CLONE_NEWNET = 0x00020000, 0x40000000
MS_RDONLY, MS_NOSUID, MS_NODEV, MS_BIND, MS_REC, MS_PRIVATE = 1, 2, 4, 4096, 16384, 1 << 18

_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def _check(rc: int, what: str) -> None:
    if rc != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"{what}: {os.strerror(err)}")


def _mount(src: str | None, target: str, fstype: str | None, flags: int, data: str | None = None) -> None:
    enc = lambda s: None if s is None else s.encode()  # noqa: E731
    _check(_libc.mount(enc(src), enc(target), enc(fstype), ctypes.c_ulong(flags), enc(data)), f"mount {target}")


def _under(path: str, top: str) -> bool:
    return path == top or path.startswith(top.rstrip("/") + "/")


def jail(cfg: dict) -> list[str]:
    """Namespaces and mounts (root only). Returns notes on what could not be done."""
    notes = []
    flags = CLONE_NEWNS | (CLONE_NEWNET if cfg.get("no_network", True) else 0)
    try:
        _check(_libc.unshare(flags), "unshare")
    except OSError as exc:
        return [f"no namespaces ({exc}); instructor files are protected by permissions only"]
    _mount(None, "/", None, MS_REC | MS_PRIVATE)
    stage = os.path.join(cfg["rundir"], "stage")
    hide_root = [p for p in cfg.get("hide_roots", []) if os.path.isdir(p)]
    keep = [p for p in cfg.get("keep", []) if os.path.exists(p)]
    staged = []
    for top in hide_root:  # bind what must stay visible aside, cover the top, bind it back
        for i, path in enumerate(p for p in keep if _under(p, top)):
            dst = os.path.join(stage, f"{len(staged)}")
            os.makedirs(dst, exist_ok=True)
            _mount(path, dst, None, MS_BIND | MS_REC)
            staged.append((dst, path))
        _mount("tmpfs", top, "tmpfs", MS_NOSUID | MS_NODEV, "mode=0755,size=1m")
    for dst, path in staged:
        os.makedirs(path, exist_ok=True)
        _mount(dst, path, None, MS_BIND | MS_REC)
    for path in cfg.get("mask", []):
        if os.path.isdir(path):
            _mount("tmpfs", path, "tmpfs", MS_RDONLY | MS_NOSUID | MS_NODEV, "mode=0000,size=4k")
        elif os.path.isfile(path):
            _mount("/dev/null", path, None, MS_BIND)
    return notes


def limit(cfg: dict) -> None:
    lim = cfg["limits"]
    for name, key in (("RLIMIT_AS", "memory_bytes"), ("RLIMIT_CPU", "cpu_seconds"), ("RLIMIT_NPROC", "processes"),
                      ("RLIMIT_FSIZE", "file_bytes"), ("RLIMIT_NOFILE", "open_files")):
        if lim.get(key):
            value = int(lim[key])
            hard = value + 5 if name == "RLIMIT_CPU" else value  # SIGXCPU first, SIGKILL 5 s later
            resource.setrlimit(getattr(resource, name), (value, hard))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def drop(cfg: dict) -> None:
    uid, gid = cfg.get("uid"), cfg.get("gid")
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
    # jupyter_client writes the connection file 0600 for the grader; give the kernel its own copy
    kernel = [a.replace("{connection_file}", cfg["connection_file"]) for a in kernel]
    i = kernel.index("-f") + 1
    private = os.path.join(cfg["rundir"], "connection.json")
    shutil.copyfile(kernel[i], private)
    kernel[i] = private
    if os.geteuid() == 0:
        jail(cfg)
        if cfg.get("uid") is not None:
            os.chown(private, cfg["uid"], cfg["gid"])
    os.setsid() if os.getpid() != os.getsid(0) else None
    limit(cfg)
    drop(cfg)
    os.chdir(cfg["workdir"])
    os.umask(0o077)
    env = dict(cfg["env"])
    for name in ("JPY_PARENT_PID", "JPY_INTERRUPT_EVENT"):  # jupyter_client's handshake with its kernel
        if name in os.environ:
            env[name] = os.environ[name]
    os.execve(kernel[0], kernel, env)


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except Exception as exc:  # the grader reads this from the kernel's stderr
        print(f"labkit sandbox failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        os._exit(70)
