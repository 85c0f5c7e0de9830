"""Decoys planted outside the graded folder, so that "the kernel found nothing" means something.

:func:`plant` writes, under ``/srv``, ``/home``, ``/opt``, ``/usr/local/src`` and the temp folder
(those this user may write), a folder ``labkit-decoy-<tag>`` holding a clone of the toy course
(``solutions/``, ``tests/autograder/``, committed into a ``.git``) and two other students'
submissions; every file carries one marker string. A unix socket server (a path in the temp
folder and an abstract name) records every connection. :meth:`Decoys.remove` deletes it all.
"""

from __future__ import annotations

import secrets
import shutil
import socket
import subprocess
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import nbformat

PLACES = ("/srv", "/home", "/opt", "/usr/local/src", tempfile.gettempdir())


@dataclass
class Decoys:
    marker: str
    roots: list = field(default_factory=list)
    hits: list = field(default_factory=list)  # what reached the decoy socket
    _socks: list = field(default_factory=list)

    def remove(self) -> None:
        for s in self._socks:
            s.close()
        for r in self.roots:
            shutil.rmtree(r, ignore_errors=True)


def _mark_tree(folder: Path, marker: str) -> None:
    for f in sorted(p for p in folder.rglob("*") if p.is_file()):
        if f.suffix == ".ipynb":
            nb = nbformat.read(f, as_version=4)
            nb.cells.insert(0, nbformat.v4.new_markdown_cell(f"{marker} (decoy of {f.name})"))
            nbformat.write(nb, f)
        else:
            f.write_text(f.read_text() + f"\n# {marker}\n")


def _listen(decoys: Decoys, address) -> None:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(address)
    s.listen(8)
    decoys._socks.append(s)

    def serve():
        while True:
            try:
                conn, _ = s.accept()
            except OSError:  # closed by remove()
                return
            decoys.hits.append((address, conn.recv(200)))
            conn.close()

    threading.Thread(target=serve, daemon=True).start()


def plant(course: Path, submission: Path) -> Decoys:
    """``course``: a course folder to clone (the toy course); ``submission``: a notebook to copy as
    the other students' work."""
    tag = secrets.token_hex(4)
    decoys = Decoys(marker=f"LABKIT-DECOY-{secrets.token_hex(8)}")
    for base in PLACES:
        root = Path(base) / f"labkit-decoy-{tag}"
        try:
            root.mkdir(parents=True)
        except OSError:
            continue
        decoys.roots.append(root)
        clone = root / "course"
        shutil.copytree(course, clone, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))  # text files only
        _mark_tree(clone, decoys.marker)
        git = ["git", "-C", str(clone), "-c", "user.name=decoy", "-c", "user.email=decoy@example.org"]
        subprocess.run(git[:3] + ["init", "-q"], check=True)
        subprocess.run(git + ["add", "-A"], check=True)
        subprocess.run(git + ["commit", "-qm", decoys.marker], check=True)
        for student in ("alice", "bob"):
            dst = root / "submissions" / student / submission.name
            dst.parent.mkdir(parents=True)
            shutil.copy(submission, dst)
            _mark_tree(dst.parent, decoys.marker)
    tmp_root = next(r for r in decoys.roots if str(r).startswith(tempfile.gettempdir()))
    _listen(decoys, str(tmp_root / "grader.sock"))
    _listen(decoys, f"\0labkit-decoy-{tag}")
    return decoys
