"""What a kernel really gets (issue 20), measured, never assumed from the grader's own uid.

Once per process and mode, :func:`of` starts the kernel's own launcher (the same bwrap command line,
uid drop, limits and environment as a kernel, :meth:`labkit.grader.sandboxed.execute.Sandbox.start_argv`) with a
small script instead of ipykernel. It reports its uid, which namespaces it shares with the grader,
and, for each folder the kernel must not see (the run's mask: the instructor's ``solutions/`` and
``tests/``, ``OUT``; on Gradescope ``source/`` and ``results/``), whether listing it, reading the files
in it and creating a file in it was refused. The sentence of :func:`statement` is what grader.log,
the feedback page (without a sandbox) and Gradescope's results.json say.

Grading refuses (:class:`labkit.grader.sandboxed.sandbox.Unavailable`) when that kernel could not start as its
uid (the message names the path it cannot execute or read and the fix), ran as root, or — as root,
which can prevent it — could read or write a masked folder. Without a sandbox, root first makes the
masked folders root-only (:func:`protect`): the kernel's uid shares the machine's file system.
"""

from __future__ import annotations

import json
import os
import secrets
import subprocess
import sys
from pathlib import Path

from labkit.grader.sandboxed import sandbox
from labkit.grader.sandboxed.sandbox import Unavailable

NAMESPACES = ("pid", "mnt", "net", "ipc", "uts", "user")
FIX = (
    "install a Python every user can run (Debian/Ubuntu: apt-get install python3.11 python3.11-venv, and "
    "the course's venv outside root's home, e.g. /opt/labkit-venv — pyenv under /root is not), or make that "
    "path and every folder above it readable and searchable by all (chmod o+rx); Gradescope's setup.sh "
    "installs and checks such a Python at build time"
)
SCRIPT = r"""
import json, os, sys
t = json.loads(sys.argv[1])
def ns(n):
    try:
        return os.readlink('/proc/self/ns/' + n)
    except OSError:
        return None
def tried(fn):
    try:
        return 'allowed' if fn() is not False else 'empty'
    except FileNotFoundError:
        return 'absent'
    except PermissionError:
        return 'refused'
    except OSError as e:
        return 'refused' if e.errno in (1, 13, 30) else f'error {e.errno}'
def write(d):
    name = os.path.join(d, t['probe'])
    os.close(os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    os.unlink(name)
out = {'uid': os.getuid(), 'euid': os.geteuid(), 'groups': os.getgroups(),
       'ns': {n: ns(n) for n in t['ns']}, 'read': {}, 'write': {}}
for p in t['dirs']:
    out['read'][p] = tried(lambda: bool(os.listdir(p)))
    out['write'][p] = tried(lambda: write(p))
for p in t['files']:
    out['read'][p] = tried(lambda: open(p, 'rb').read(1) or True)
print('LABKIT-ISOLATION ' + json.dumps(out))
"""

_MEASURED: dict = {}  # key -> (measurement, statement), one per process and mode


def targets(mask) -> dict:
    """The masked folders that exist and up to 20 files in each (listed as the grader sees them)."""
    dirs = [str(p) for p in map(Path, mask) if p.is_dir()]
    files = []
    for d in dirs:
        found = [os.path.join(h, f) for h, _, fs in os.walk(d) for f in fs]
        files += sorted(found)[:20]
    return {
        "dirs": dirs,
        "files": files,
        "ns": list(NAMESPACES),
        "probe": f".labkit-write-check-{secrets.token_hex(4)}",
    }


def protect(mask) -> list[str]:
    """Root without a sandbox: make each masked folder root-only (the kernel's uid shares this file
    system, and other users may read what the instructor left world-readable). Returns those changed."""
    changed = []
    for p in map(Path, mask):
        try:
            mode = p.stat().st_mode & 0o7777
            if p.is_dir() and mode & 0o077:
                os.chmod(p, mode & ~0o077)
                changed.append(f"{p} ({oct(mode)[2:]} -> {oct(mode & ~0o077)[2:]})")
        except OSError:
            pass
    return changed


def measure(sb, mask) -> dict:
    """Start ``sb``'s launcher with :data:`SCRIPT` as the kernel; its report (``error`` if it failed)."""
    t = targets(mask)
    argv, work = sb.start_argv([sys.executable, "-c", SCRIPT, json.dumps(t)])
    conn = work.parent / "connection-grader.json"  # the launcher reads one before it drops root
    conn.write_text("{}")
    os.chmod(conn, 0o600)
    try:
        proc = subprocess.run(
            argv, cwd=str(work), env=sb.start_kwargs(None)["env"], capture_output=True, text=True, timeout=120
        )
    finally:
        sb.kill_leftovers()
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("LABKIT-ISOLATION ")]
    if proc.returncode != 0 or not lines:
        return {"error": (proc.stderr.strip() or f"exit {proc.returncode}")[-600:]}
    m = json.loads(lines[-1].split(" ", 1)[1])
    mine = {n: _ns(n) for n in NAMESPACES}
    m["own"] = [n for n in NAMESPACES if m["ns"].get(n) and m["ns"][n] != mine[n]]
    m["dirs"] = t["dirs"]
    return m


def _ns(name: str):
    try:
        return os.readlink(f"/proc/self/ns/{name}")
    except OSError:
        return None


def blocked(uid: int) -> str | None:
    """Without a sandbox, the first path of the interpreter or its environment that a user with no
    groups cannot pass, read or execute, in words (None if there is none)."""
    facts = sandbox._python_facts()
    exe = os.path.abspath(sys.executable)
    need = [(exe, 0o001, "execute"), (os.path.realpath(exe), 0o001, "execute")]
    need += [
        (os.path.realpath(p), 0o005, "read")
        for p in facts["prefixes"] + facts["path"] + facts["labkit"]
        if os.path.isabs(p) and os.path.isdir(p)
    ]
    for path, bits, what in need:
        chain = [path]
        while chain[-1] != "/":
            chain.append(os.path.dirname(chain[-1]))
        for p in reversed(chain):  # from / down: the first folder that stops it
            want = bits if p == path else 0o001
            mode = os.stat(p).st_mode
            if mode & want != want:
                reach = "pass through" if p != path else what
                return (
                    f"the kernel's uid {uid} cannot {reach} {p} (mode {oct(mode & 0o7777)[2:]}, on the way to "
                    f"{path}), so it cannot run this Python ({sys.executable})"
                )
    return None


def statement(m: dict, sandboxed: bool, uid_is_slot: bool) -> str:
    """The isolation sentence, from a measurement."""
    uid = m["uid"]
    who = f"uid {uid}, not root" if uid != 0 else "uid 0 (ROOT)"
    if not uid_is_slot and uid != 0:
        who += ", the grader's own user"
    shared = [n for n in ("pid", "mnt", "net") if n not in m["own"]]
    own = ", ".join(m["own"]) or "none"
    ns = f"own namespaces: {own}"
    if shared:
        ns += (
            f"; shares the machine's {', '.join(shared)} namespaces (it can see the machine's processes, "
            "network and every file every user may read)"
        )
    verdict = []
    for d in m["dirs"]:
        read = {m["read"][d]} | {m["read"][f] for f in m["read"] if f.startswith(d.rstrip("/") + "/")}
        r = (
            "READABLE"
            if "allowed" in read
            else "absent"
            if read <= {"absent"}
            else "listable, empty"
            if "empty" in read
            else "read refused"
        )
        w = "WRITABLE" if m["write"].get(d) == "allowed" else "not writable"
        verdict.append(f"{d}: {r}, {w}")
    folders = "; ".join(verdict) or "none to check"
    tail = f"; after each kernel every process of uid {uid} is killed" if uid_is_slot and "pid" in shared else ""
    mode = "bubblewrap sandbox" if sandboxed else "NO sandbox"
    return f"isolation (measured as the kernel, {mode}): {who}; {ns}; the grader's folders: {folders}{tail}"


def refusal(m: dict, sb) -> str | None:
    """Why grading must not go on with this kernel (None: it may)."""
    if "error" in m:
        path = blocked(sb.uid) if sb.uid is not None else None  # bwrap binds the same paths with their modes
        why = f"{path} ({m['error'][-300:]})" if path else m["error"]
        return f"no kernel can start as the grading uid: {why}; fix: {FIX}"
    if m["uid"] == 0 or m["euid"] == 0:
        return "the kernel would run as root; labkit never grades so"
    if os.geteuid() == 0:
        bad = [f for f, r in m["read"].items() if r == "allowed"] + [d for d, w in m["write"].items() if w == "allowed"]
        if bad:
            return (
                f"the kernel's uid {m['uid']} could read or write what it must not: {', '.join(bad[:5])}; "
                "make those folders root-only (chmod go-rwx) or grade with bubblewrap"
            )
    return None


def of(sb, mask) -> str:
    """The measured isolation sentence for kernels like ``sb``'s (measured once per process and mode);
    raises :class:`Unavailable` when grading must refuse."""
    changed = protect(mask) if os.geteuid() == 0 and not sb.limits.sandbox else []
    key = (sb.limits.sandbox, sb.uid, tuple(sorted(map(str, mask))))
    if key not in _MEASURED:
        m = measure(sb, mask)
        why = refusal(m, sb)
        if why:
            raise Unavailable(why)
        _MEASURED[key] = statement(m, sb.limits.sandbox, sb.uid is not None)
    if changed:
        return _MEASURED[key] + f" (made root-only first: {', '.join(changed)})"
    return _MEASURED[key]
