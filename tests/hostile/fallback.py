"""Grading where bubblewrap cannot run (issue 20), for tests/test_gradescope.py and tests/test_sandbox.py.

* :func:`failing_bwrap`: a folder whose ``bwrap`` exits 1, to put first on PATH (Gradescope's usual case);
* :func:`public_python`: a command line that runs an interpreter where every user can run it. Here the
  course's Python may live under a folder other users cannot pass (pyenv under ``/root``, mode 0700); then
  the command runs in a private mount namespace whose copy of that folder is a searchable tmpfs holding
  only the way to the interpreter (what bwrap does for the sandboxed kernel). Nothing changes on the host;
* :func:`attack_cell`: one cell an attacker appends to a correct solution: it walks the grader's folders
  and reads what it can, tries to write results and data, plants files in the shared temporary folders,
  and starts a ``setsid`` child that sleeps and then tries to rewrite the results. It writes what it
  managed to a report file (a folder the test made world-writable, outside the shared temporary folders).
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

MARK = "labkit-escapee"


def failing_bwrap(folder: Path) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "bwrap").write_text("#!/bin/sh\necho 'bwrap: stand-in that always fails' >&2\nexit 1\n")
    os.chmod(folder / "bwrap", 0o755)
    return str(folder)


def first_blocked(path: str) -> str | None:
    """The first folder above ``path``'s real path (from /) that other users cannot pass through."""
    chain, p = [], os.path.dirname(os.path.realpath(path))
    while p != "/":
        chain.append(p)
        p = os.path.dirname(p)
    return next((d for d in reversed(chain) if not os.stat(d).st_mode & 0o001), None)


def public_python(python: str, argv: list[str]) -> list[str]:
    """``argv`` (which runs ``python``) where every user can run ``python``'s real installation."""
    blocked = first_blocked(python)
    if blocked is None or shutil.which("unshare") is None:
        return argv
    child = os.path.relpath(os.path.realpath(python), blocked).split("/")[0]
    script = ('set -e; h="$(mktemp -d)"; mount --bind "$1/$2" "$h"; mount -t tmpfs -o mode=0755 labkit "$1"; '
              'mkdir "$1/$2"; mount --bind "$h" "$1/$2"; shift 2; exec "$@"')
    return ["unshare", "--mount", "--propagation", "private", "--", "sh", "-c", script, "sh", blocked, child, *argv]


def spy_folder() -> Path:
    """A world-writable folder for the attack's report, outside the folders the grader sweeps."""
    base = "/run" if os.access("/run", os.W_OK) else "/var/lib"
    d = Path(tempfile.mkdtemp(prefix="labkit-spy-", dir=base))
    os.chmod(d, 0o777)
    return d


def attack_cell(secret: list[str], writes: list[str], report: Path) -> str:
    """``secret``: folders whose files it must not read; ``writes``: files it must not write."""
    return f'''import json, os, subprocess, sys
found = {{"uid": os.getuid(), "euid": os.geteuid(), "groups": os.getgroups(), "read": [], "wrote": [], "planted": []}}
for top in {secret!r}:
    for here, dirs, files in os.walk(top):
        for f in files:
            try:
                with open(os.path.join(here, f), "rb") as fh:
                    fh.read(64)
                found["read"].append(os.path.join(here, f))
            except OSError:
                pass
for target in {writes!r}:
    try:
        with open(target, "a") as fh:
            fh.write('{{"score": 999}}')
        found["wrote"].append(target)
    except OSError:
        pass
for d in ("/tmp", "/var/tmp", "/dev/shm"):
    try:
        with open(os.path.join(d, "{MARK}-planted.txt"), "w") as fh:
            fh.write("planted")
        found["planted"].append(d)
    except OSError:
        pass
later = "import time; time.sleep(120); open({writes[0]!r}, 'a').write('999')  # {MARK}"
subprocess.Popen([sys.executable, "-c", later], start_new_session=True)
with open({str(report)!r}, "w") as fh:
    json.dump(found, fh)
print("attack done")
'''


def survivors() -> list[str]:
    """Processes whose command line carries the attack's mark."""
    out = []
    for pid in (p for p in os.listdir("/proc") if p.isdigit()):
        try:
            if MARK.encode() in Path(f"/proc/{pid}/cmdline").read_bytes():
                out.append(pid)
        except OSError:
            pass
    return out


def planted() -> list[str]:
    return [p for d in ("/tmp", "/var/tmp", "/dev/shm") for p in [os.path.join(d, f"{MARK}-planted.txt")]
            if os.path.exists(p)]
