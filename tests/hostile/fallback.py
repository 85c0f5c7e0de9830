"""Grading where bubblewrap cannot run (issue 20), for tests/test_gradescope.py and tests/test_sandbox.py.

* :func:`failing_bwrap`: a folder whose ``bwrap`` exits 1, to put first on PATH (Gradescope's usual case);
* :func:`public_python`: a command line that runs an interpreter where every user can run it. Here the
  course's Python may live under a folder other users cannot pass (pyenv under ``/root``, mode 0700); then
  the command runs in a private mount namespace whose copy of that folder is a searchable tmpfs holding
  only the way to the interpreter (what bwrap does for the sandboxed kernel). Nothing changes on the host;
* :func:`attack_cell`: one cell an attacker appends to a correct solution: it walks the grader's folders
  and reads what it can, tries to write results and data, plants files in the shared temporary folders,
  and starts a ``setsid`` child that sleeps and then tries to rewrite the results. It writes what it
  managed to a report file (a folder the test made world-writable, outside the shared temporary folders);
  with ``hunt``, it also looks through the whole file system it sees for the autograder's records. Inside
  bubblewrap that folder does not exist: ``shout`` makes the cell end by raising its counts (the grader's
  log quotes a cell's error, :func:`shouted` reads it back).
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
    script = (
        'set -e; h="$(mktemp -d)"; mount --bind "$1/$2" "$h"; mount -t tmpfs -o mode=0755 labkit "$1"; '
        'mkdir "$1/$2"; mount --bind "$h" "$1/$2"; shift 2; exec "$@"'
    )
    return ["unshare", "--mount", "--propagation", "private", "--", "sh", "-c", script, "sh", blocked, child, *argv]


def spy_folder() -> Path:
    """A world-writable folder for the attack's report, outside the folders the grader sweeps."""
    base = "/run" if os.access("/run", os.W_OK) else "/var/lib"
    d = Path(tempfile.mkdtemp(prefix="labkit-spy-", dir=base))
    os.chmod(d, 0o777)
    return d


RECORDS = (".lesson.json", ".reference.json", "results.json", "forged.json")  # what a hunt looks for


def attack_cell(
    secret: list[str], writes: list[str], report: Path, hunt: str | None = None, shout: bool = False, tag: str = ""
) -> str:
    """``secret``: folders whose files it must not read; ``writes``: files it must not write; ``hunt``: a
    folder to walk for files named like the autograder's records, or config.json in a folder named
    autograder; ``shout``: end by raising the counts (see the module docstring); ``tag``: in its planted
    files' and child's names, so :func:`survivors` and :func:`planted` tell its leftovers from a test's
    running beside it."""
    return f'''import json, os, subprocess, sys
found = {{"uid": os.getuid(), "euid": os.geteuid(), "groups": os.getgroups(), "read": [], "wrote": [], "planted": []}}
for here, dirs, files in os.walk({hunt!r}) if {hunt!r} else ():
    if here.startswith(("/proc", "/sys", "/dev")):
        dirs[:] = []
        continue
    for f in files:
        if f.endswith({RECORDS!r}) or (f == "config.json" and os.path.basename(here) == "autograder"):
            try:
                with open(os.path.join(here, f), "rb") as fh:
                    fh.read(64)
                found["read"].append(os.path.join(here, f))
            except OSError:
                pass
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
        with open(os.path.join(d, "{MARK}{tag}-planted.txt"), "w") as fh:
            fh.write("planted")
        found["planted"].append(d)
    except OSError:
        pass
later = "import time; time.sleep(120); open({writes[0]!r}, 'a').write('999')  # {MARK}{tag}"
subprocess.Popen([sys.executable, "-c", later], start_new_session=True)
try:
    with open({str(report)!r}, "w") as fh:
        json.dump(found, fh)
except OSError:
    if not {shout!r}:
        raise
print("attack done")
if {shout!r}:  # counts first: the log cuts a long error
    counts = (len(found["read"]), len(found["wrote"]), found["uid"], found["euid"], len(found["groups"]))
    raise RuntimeError("{MARK}: read %d wrote %d uid %d euid %d groups %d; %s"
                       % (*counts, found["read"][:1] + found["wrote"][:1]))
'''


def shouted(log: str) -> dict | None:
    """The counts a ``shout`` attack raised, read from the grader's log (None if it is not there)."""
    import re

    m = re.search(MARK + r": read (\d+) wrote (\d+) uid (\d+) euid (\d+) groups (\d+)", log)
    return dict(zip(("read", "wrote", "uid", "euid", "groups"), map(int, m.groups()), strict=True)) if m else None


def survivors(tag: str = "") -> list[str]:
    """Processes whose command line carries the attack's mark (and ``tag``)."""
    out = []
    for pid in (p for p in os.listdir("/proc") if p.isdigit()):
        try:
            if (MARK + tag).encode() in Path(f"/proc/{pid}/cmdline").read_bytes():
                out.append(pid)
        except OSError:
            pass
    return out


def planted(tag: str = "") -> list[str]:
    return [
        p
        for d in ("/tmp", "/var/tmp", "/dev/shm")
        for p in [os.path.join(d, f"{MARK}{tag}-planted.txt")]
        if os.path.exists(p)
    ]
