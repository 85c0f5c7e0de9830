"""``labkit gradescope LESSON... -o autograder.zip``: a Gradescope autograder, and what it runs there.

Gradescope builds one image from the zip (``setup.sh`` at its root, run once as root) and grades every
submission in a fresh container from it: it places the student's files in ``/autograder/submission/``
and runs ``run_autograder``, which must write ``/autograder/results/results.json``. The zip holds::

    setup.sh, run_autograder      Gradescope's two entry points
    requirements.txt              environment.txt's pins, less test tooling and dask (as the student bundle)
    pyproject.toml, README.md, labkit/   the labkit package, installed by setup.sh
    autograder/config.json        the zip's seed, lessons and labkit version
    autograder/<stem>.lesson.json the lesson record (:class:`labkit.grader.records.lessons.Lesson`): points, grading
                                  parameters, timeouts, the hidden tests' text, and the solution's
                                  exercise cells that other exercises USE (trusted while probing)
    autograder/<stem>.reference.json  the reference evidence, computed at build time for the seed

No solution notebook and no ``solutions/`` folder: the evidence replaces the reference run, and only
exercise cells some other exercise uses ship (the rest keep their names, not their code).

In the container :func:`run` grades each lesson's notebook with the same job function as ``labkit
grade`` (:func:`labkit.grader.job.run`), so the points per exercise are the same for
the same notebook and seed. Sandbox: Gradescope runs the container as root, usually without the
privileges bubblewrap needs. :func:`sandbox_limits` tries bwrap; when it cannot start a sandbox, grading
runs with ``Limits(sandbox=False)`` — the container is the sandbox. Either way the kernel runs as an
unprivileged uid (never root) and the autograder's own files (``source/``, ``results/``) are made
root-only first; then :func:`prepare` starts the kernel's launcher once as that uid and measures what it
gets (:mod:`labkit.grader.sandboxed.isolation`): results.json says what was measured, and grading refuses (no
results.json; a message naming the path and the fix) when that kernel cannot run this Python or could
read or write those files. ``setup.sh`` runs the same check (``--check``) when the image is built.
After each submission every process of the kernel's uid is killed before results.json is written.
Both scripts start every Python from ``/`` with ``-I``, and grading refuses when the labkit it imported is
not the one its kernels import (:func:`labkit.grader.sandboxed.which_labkit.check_same_labkit`).

:func:`try_zip` (``labkit gradescope --try ZIP``) does what Gradescope does with the zip, as root, in a
scratch AUTOGRADER_ROOT: unpack, run its ``setup.sh`` as shipped, then ``run_autograder`` per notebook.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import replace
from pathlib import Path

import labkit
from labkit.grader.backends import uid_slots
from labkit.grader.backends.gradescope_scripts import SCRIPTS
from labkit.grader.judging import reference
from labkit.grader.records import record
from labkit.grader.records.lessons import Lesson, Registry
from labkit.grader.sandboxed.limits import Limits
from labkit.registry import course_root
from labkit.release import student_requirements

DATA = "autograder"  # the zip's folder of lesson records and evidence


# ------------------------------------------------------------------------------ build (instructor)
def shipped_record(lesson: Lesson) -> Lesson:
    """The record as the zip holds it: no solution path, and the source of an exercise cell only where
    another exercise USES it (the names stay: the probe of an exercise skips its own names)."""
    hidden = lesson.hidden()
    needed = {d for ex in lesson.exercises for d in hidden.uses(ex) if d != ex}
    trusted = {ex: (names, src if ex in needed else "") for ex, (names, src) in lesson.trusted.items()}
    return replace(lesson, trusted=trusted, solution=None)


def _course_file(root: Path, name: str) -> Path:
    """``name`` of the course folder, else of the clone labkit is installed from (a test course
    holds lessons only)."""
    return Path(root) / name if (Path(root) / name).exists() else course_root() / name


def build(
    stems: list[str], out: Path, seed: int | None = None, root: Path | None = None, limits: Limits | None = None
) -> dict:
    """Write the autograder zip for ``stems`` to ``out``; returns its config (seed, lessons, labkit)."""
    from labkit.grader import job as job_function
    from labkit.grader.backends.pool import _mask
    from labkit.grader.sandboxed.which_labkit import check_same_labkit

    check_same_labkit()  # the reference runs in kernels too
    root = Path(root or course_root())
    registry = Registry(root)
    lessons = [registry.get(s) for s in stems]  # LookupError names what is missing
    drawn = seed is None
    seed = secrets.randbelow(2**31) if seed is None else int(seed)
    config = {"seed": seed, "lessons": [lesson.stem for lesson in lessons], "labkit": labkit.__version__}
    with tempfile.TemporaryDirectory(prefix="labkit-gradescope-") as d:
        stage = Path(d)
        for lesson in lessons:
            # a seed given with --seed is the instructor's: a reference that loses points there refuses the build
            job = reference.job(lesson, seed, limits or Limits(), _mask(root, Path(out).resolve().parent), redraw=drawn)
            with uid_slots.slot() as n:
                evidence = job_function.run(job, n)
            shipped_record(lesson).write(stage / DATA / f"{lesson.stem}.lesson.json")
            reference.write(stage / DATA / f"{lesson.stem}.reference.json", lesson, seed, evidence)
        record.atomic_write(stage / DATA / "config.json", json.dumps(config, indent=1))
        # the student bundle's pins (environment.txt less test tooling and dask; "." = this labkit)
        record.atomic_write(
            stage / "requirements.txt", student_requirements(_course_file(root, "environment.txt").parent)
        )
        record.atomic_write(stage / "README.md", _readme(config))
        shutil.copy(_course_file(root, "pyproject.toml"), stage / "pyproject.toml")
        shutil.copytree(
            Path(labkit.__file__).resolve().parent,
            stage / "labkit",
            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"),
        )
        for name, text in SCRIPTS.items():
            record.atomic_write(stage / name, text)
        _write_zip(stage, Path(out))
    return config


def _write_zip(stage: Path, out: Path) -> None:
    """Everything under ``stage`` at the zip's root (Gradescope looks for the scripts there), the scripts
    executable, fixed timestamps (the zip's bytes depend on its content only)."""
    tmp = out.with_name(f".{out.name}.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(q for q in stage.rglob("*") if q.is_file()):
            name = p.relative_to(stage).as_posix()
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.external_attr = (0o755 if name in SCRIPTS else 0o644) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, p.read_bytes())
    os.replace(tmp, out)


def _readme(config: dict) -> str:
    return (
        f"# labkit autograder\n\nLessons: {', '.join(config['lessons'])}. Seed: {config['seed']}. "
        f"labkit {config['labkit']}.\n\nBuilt by `labkit gradescope`; upload this zip as the assignment's "
        "autograder (the course's docs/gradescope.md says how, and how a regrade works).\n"
    )


# ------------------------------------------------------------------------------ run (in the container)
def sandbox_limits() -> tuple[Limits, str]:
    """Limits for this container and what was tried: bubblewrap when it can start a sandbox here, else
    ``Limits(sandbox=False)`` (the container is the sandbox). What the kernel then gets is measured
    (:func:`prepare`), not said here."""
    from labkit.grader.sandboxed import sandbox

    try:
        return Limits(), f"sandbox: {sandbox.check()}."
    except sandbox.Unavailable as exc:
        return Limits(sandbox=False), (
            "sandbox: bubblewrap cannot run in this container, so the kernel ran without it (Limits(sandbox=False)); "
            f"the container is the sandbox. ({str(exc)[:300]})"
        )


def prepare(root: Path) -> tuple[Path, Path, list, Limits, str]:
    """Make the autograder's files root-only, pick the limits and measure what a kernel gets here:
    ``(data, results, mask, limits, how)``. Raises :class:`labkit.grader.sandboxed.sandbox.Unavailable` (what is
    wrong, the path, the fix) when grading must refuse."""
    from labkit.grader.sandboxed.which_labkit import check_same_labkit

    check_same_labkit()  # first: a grader importing source/labkit would need it readable to the kernel
    data, results = root / "source" / DATA, root / "results"
    results.mkdir(parents=True, exist_ok=True)
    if os.geteuid() == 0:  # what the kernel's uid must neither read (evidence, hidden tests) nor write
        os.chmod(data, 0o700)
        os.chmod(results, 0o755)
        os.chmod(root, root.stat().st_mode | 0o011)  # but it must pass through ROOT to reach ROOT/venv
    mask = [str(root / "source"), str(results)]
    limits, why = sandbox_limits()
    return data, results, mask, limits, f"{why} {uid_slots.preflight(limits, mask)}"


def run(root: Path | None = None) -> dict:
    """Grade ``ROOT/submission/`` as the zip's lessons and write ``ROOT/results/results.json``
    (``ROOT``: ``$AUTOGRADER_ROOT`` or ``/autograder``); returns what it wrote."""
    import time

    from labkit.grader import job as job_function
    from labkit.grader.records.results import Job, Result, Scored, SubmissionStatus
    from labkit.grader.submission import ungraded

    t0 = time.monotonic()
    root = Path(root or os.environ.get("AUTOGRADER_ROOT") or "/autograder")
    data, results, mask, limits, how = prepare(root)  # refuses here, before any submission runs
    config = json.loads((data / "config.json").read_text())
    seed = int(config["seed"])
    found = notebooks(root / "submission")
    states = []
    for stem in config["lessons"]:
        lesson = Lesson.read(data / f"{stem}.lesson.json")
        evidence = reference.read(data / f"{stem}.reference.json", lesson, seed)
        if evidence is None:  # the instructor's problem: fail loudly, so Gradescope shows it
            raise RuntimeError(f"the reference evidence of {stem} does not match this labkit: rebuild the zip")
        path, why = pick(found, stem, len(config["lessons"]))
        if path is None:
            g = ungraded(lesson, SubmissionStatus.MISSING, why)
        else:
            job = Job(path.read_bytes(), lesson, seed, evidence, limits, tuple(mask), path.name, "gradescope")
            with uid_slots.slot() as n:  # the one job function, as on a pool or Dask worker
                g = job_function.run(job, n)
                _end_of_kernels(limits, n)
        states.append(Scored(Result.of(g, "gradescope", str(path or ""), stem, None)))
        print(f"{stem}: {g.status}, {g.points:g}/{g.max_points:g} ({path or why})")
        for line in g.log:  # stdout is the instructor's view (stdout_visibility: hidden)
            print(f"  {line}")
    out = results_json(states, how, config, time.monotonic() - t0)
    record.atomic_write(results / "results.json", json.dumps(out, indent=2))
    print(how)
    return out


def _end_of_kernels(limits: Limits, slot: int) -> None:
    """Nothing of the kernel's uid runs on once its submission is graded (a pre-started kernel, a
    ``setsid`` child): killed and waited for before results.json is written."""
    from labkit.grader.sandboxed import execute

    execute._drop_spares()
    if os.geteuid() == 0:
        uid = limits.base_uid + slot
        execute.Sandbox(Path("/nonexistent"), uid, uid, limits).kill_leftovers()


def notebooks(folder: Path) -> list[Path]:
    """The submission's notebooks (Jupyter checkpoints and macOS zip debris left out)."""
    skip = {".ipynb_checkpoints", "__MACOSX"}
    return sorted(
        p
        for p in Path(folder).rglob("*.ipynb")
        if p.is_file() and not skip & set(p.parts) and not p.name.startswith("._")
    )


def pick(found: list[Path], stem: str, n_lessons: int) -> tuple[Path | None, str]:
    """The notebook to grade as ``stem``: one whose metadata (or name) says ``stem``; with a one-lesson
    zip, a lone notebook of any name (grading then says what is wrong with it); else none, and why."""
    from labkit.grader.sandboxed.load import peek

    ours = [p for p in found if peek(p, p.read_bytes()).lesson == stem]
    if ours:
        return min(ours, key=lambda p: (p.name != f"{stem}.ipynb", str(p))), ""
    if n_lessons == 1 and len(found) == 1:
        return found[0], ""
    names = ", ".join(p.name for p in found) or "no .ipynb file"
    return None, f"no notebook of lesson {stem} in your submission ({names}): upload {stem}.ipynb"


def results_json(states: list, how: str, config: dict, seconds: float = 0.0) -> dict:
    """Gradescope's results.json for the lessons' records (:class:`labkit.grader.records.results.Scored`): one
    test per exercise (the same fields as ``OUT/results/``, :func:`labkit.grader.records.record.gradescope`) and
    one per written question, which carries no score (it is graded by hand, in Gradescope's own manual grading)."""
    tests, lines, total = [], [], 0.0
    for st in states:
        r = st.result
        prefix = f"{r.lesson} " if len(states) > 1 else ""
        gs = record.gradescope(st)
        for t in gs["tests"][: len(r.outcomes)]:
            tests.append(dict(t, name=prefix + t["name"]))
        for q in r.questions:
            found = "an answer was found" if q.answered else "no answer was found under the question"
            tests.append(
                {
                    "name": f"{prefix}{q.name}: written answer, {q.points:g} points, graded by hand",
                    "output": f"{found}; your instructor grades it by hand",
                    "tags": ["manual"],
                    "visibility": "visible",
                }
            )
        total += gs["score"]
        if gs["output"]:
            lines.append(prefix + gs["output"])
    return {
        "score": total,
        "execution_time": round(seconds),
        "output": "\n".join(lines + [how]),
        "visibility": "visible",
        "stdout_visibility": "hidden",
        "tests": tests,
        "extra_data": {
            "seed": config["seed"],
            "labkit": config["labkit"],
            "status": {st.result.lesson: st.result.status.value for st in states},
            # which draw of each exercise's inputs was judged (0: the seed's first; the reference's redraws)
            "draws": {st.result.lesson: record.gradescope(st)["extra_data"]["draws"] for st in states},
        },
    }


# ------------------------------------------------------------------------------ try (the instructor, as root)
SCRATCH = "/var/tmp"  # not /tmp: the kernel's sandbox mounts a private /tmp, which would hide ROOT/venv
NEEDS_ROOT = (
    "labkit gradescope --try runs the zip's setup.sh as root, as Gradescope's image build does "
    "(apt-get install, a Python, a venv): run it as root in a throwaway container or a scratch VM "
    "(docs/gradescope.md), not on a machine you care about"
)


def zip_config(zip_path: Path) -> dict:
    """The config of an autograder zip; ValueError naming what is wrong when it is not one."""
    try:
        with zipfile.ZipFile(zip_path) as z:
            names = set(z.namelist())
            missing = [n for n in (*SCRIPTS, f"{DATA}/config.json") if n not in names]
            if missing:
                raise ValueError(f"{zip_path} is not an autograder zip of `labkit gradescope`: no {', '.join(missing)}")
            return json.loads(z.read(f"{DATA}/config.json"))
    except (OSError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{zip_path}: not a readable zip file ({exc})") from None


def unpack(zip_path: Path, source: Path) -> dict:
    """The zip into ``source`` with its files' modes (the scripts executable, as ``unzip`` keeps them);
    returns its config. ValueError when it is not a labkit autograder zip."""
    config = zip_config(zip_path)
    with zipfile.ZipFile(zip_path) as z:
        for info in z.infolist():
            target = z.extract(info, source)  # zipfile drops absolute and ".." parts
            if info.external_attr >> 16 & 0o777:
                os.chmod(target, info.external_attr >> 16 & 0o777)
    return config


def build_image(zip_path: Path, root: Path, log) -> tuple[int, float]:
    """Gradescope's image build in ``root``, an empty AUTOGRADER_ROOT: the zip unpacked into ``root/source``
    and its ``setup.sh`` run from there with bash, as shipped, in this environment plus AUTOGRADER_ROOT
    (so a LABKIT_TORCH_INDEX_URL set here reaches it); output to ``log``. (exit status, seconds)."""
    unpack(zip_path, root / "source")
    t0 = time.monotonic()
    proc = subprocess.run(
        ["bash", "setup.sh"],
        cwd=root / "source",
        env=dict(os.environ, AUTOGRADER_ROOT=str(root)),
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    return proc.returncode, time.monotonic() - t0


def submit(
    root: Path, notebook: Path, env: dict | None = None, timeout: float | None = None
) -> tuple[dict | None, subprocess.CompletedProcess]:
    """One submission as Gradescope grades it in the image of :func:`build_image`: ``notebook`` alone in a
    fresh ``ROOT/submission/``, an empty ``ROOT/results/``, and ``ROOT/run_autograder`` (Gradescope's copy of
    the zip's) run from ``ROOT``. ``env``: the environment (default this one's), AUTOGRADER_ROOT added.
    Returns (results.json, or None where run_autograder wrote none; the finished process)."""
    for d in ("submission", "results"):
        shutil.rmtree(root / d, ignore_errors=True)
        (root / d).mkdir(mode=0o755)
    shutil.copy(notebook, root / "submission" / Path(notebook).name)
    script = root / "run_autograder"
    if not script.exists():
        shutil.copy2(root / "source" / "run_autograder", script)
    proc = subprocess.run(
        [str(script)],
        cwd=root,
        env=dict(os.environ if env is None else env, AUTOGRADER_ROOT=str(root)),
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    out = root / "results" / "results.json"
    return (json.loads(out.read_text()) if out.exists() else None), proc


def default_notebooks(lessons: list[str]) -> list[Path]:
    """The lessons' ``solutions/`` and ``lessons/`` notebooks of the course clone here (the working folder,
    else the clone labkit is installed from)."""
    for course in (Path.cwd(), course_root()):
        found = [course / folder / f"{stem}.ipynb" for stem in lessons for folder in ("solutions", "lessons")]
        if any(p.is_file() for p in found):
            return [p for p in found if p.is_file()]
    raise ValueError(
        f"no solutions/ or lessons/ notebook of {', '.join(lessons)} here: run in a course clone, "
        "or name the notebooks to grade"
    )


def try_zip(zip_path: Path, notebooks: list[Path], keep: bool = False, scratch_in: Path | None = None) -> int:
    """``labkit gradescope --try ZIP [NOTEBOOK...]``: what Gradescope does with the zip, in a scratch folder
    in ``scratch_in`` (default /var/tmp): :func:`build_image`, then :func:`submit` for each notebook (default:
    the zip's lessons' solution and student notebooks), printing each results.json's score, tests and
    output. 0 when setup.sh passed and every notebook got a results.json; 1 otherwise; PermissionError
    when not root, ValueError naming a bad argument."""
    if os.geteuid() != 0:
        raise PermissionError(NEEDS_ROOT)
    zip_path = Path(zip_path)
    if not zip_path.is_file():
        raise ValueError(f"no such zip: {zip_path}")
    scratch_in = Path(scratch_in or SCRATCH).resolve()
    if not scratch_in.is_dir():
        raise ValueError(f"--scratch {scratch_in}: no such folder")
    if any(scratch_in == Path(d) or Path(d) in scratch_in.parents for d in ("/tmp", "/dev/shm")):
        raise ValueError(
            f"--scratch {scratch_in}: the kernel's sandbox mounts a private /tmp and /dev/shm, "
            "which would hide the image's venv there; use /var/tmp or another folder"
        )
    notebooks = [Path(n) for n in notebooks] or default_notebooks(zip_config(zip_path)["lessons"])
    missing = [str(n) for n in notebooks if not n.is_file()]
    if missing:
        raise ValueError(f"no such notebook: {', '.join(missing)}")
    scratch = Path(tempfile.mkdtemp(prefix="labkit-gradescope-try-", dir=scratch_in))
    os.chmod(scratch, 0o755)  # the kernel's uid passes through it to ROOT/venv
    root, log_path = scratch / "autograder", scratch / "setup.log"
    root.mkdir(mode=0o755)
    worst = 0
    try:
        print(
            f"AUTOGRADER_ROOT={root}: {zip_path} unpacked into source/, its setup.sh run there as root "
            f"(minutes; log: {log_path})",
            flush=True,
        )
        with open(log_path, "w") as log:
            os.chmod(log_path, 0o600)
            rc, seconds = build_image(zip_path, root, log)
        if rc != 0:
            tail = log_path.read_text(errors="replace").splitlines()[-40:]
            print(
                "\n".join(tail) + f"\nsetup.sh failed (exit {rc}) after {seconds:.0f} s: Gradescope's build "
                f"would fail the same way (the whole log: {log_path})",
                flush=True,
            )
            keep = True  # the log and the half-built image, to look at
            return 1
        print(f"setup.sh: exit 0 in {seconds:.0f} s", flush=True)
        for i, nb in enumerate(notebooks, 1):
            t0 = time.monotonic()
            results, proc = submit(root, nb)
            if results is None:
                print(
                    f"{nb}: run_autograder exit {proc.returncode}, no results.json\n{proc.stderr[-3000:]}", flush=True
                )
                worst = 1
                continue
            for name, text in (
                (f"{i}-{nb.stem}.results.json", json.dumps(results, indent=2)),
                (f"{i}-{nb.stem}.stdout.txt", proc.stdout),
            ):  # for --keep; root-only, as results/
                record.atomic_write(scratch / name, text)
                os.chmod(scratch / name, 0o600)
            scored = [t for t in results["tests"] if "max_score" in t]
            print(
                f"{nb}: score {results['score']:g}/{sum(t['max_score'] for t in scored):g} "
                f"({time.monotonic() - t0:.0f} s)"
            )
            for t in results["tests"]:
                print(f"  {t['name']}: {t['score']:g}/{t['max_score']:g}" if "max_score" in t else f"  {t['name']}")
            print("  output: " + results["output"].replace("\n", "\n    "), flush=True)
        return worst
    finally:
        if keep:
            print(
                f"kept {scratch} (each notebook's results.json and run_autograder's stdout as N-NAME.results.json, "
                f"N-NAME.stdout.txt; AUTOGRADER_ROOT={root}: run {root / 'run_autograder'} from there to grade "
                f"{root / 'submission'}/ again)",
                flush=True,
            )
        else:
            shutil.rmtree(scratch, ignore_errors=True)


def main(argv: list[str]) -> int:
    """``run_autograder``'s entry point. ``--check`` (setup.sh, when the image is built) only prepares and
    measures, so a Python the kernel's uid cannot run fails the build, not a student's submission."""
    from labkit.grader.sandboxed.sandbox import Unavailable

    try:
        if "--check" in argv:  # the fallback too: bwrap may start at build time and not in a submission's container
            _, _, mask, limits, how = prepare(Path(os.environ.get("AUTOGRADER_ROOT") or "/autograder"))
            print(how)
            if limits.sandbox:
                print(f"without bubblewrap: {uid_slots.preflight(Limits(sandbox=False), mask)}")
        else:
            run()
    except Unavailable as exc:
        print(f"labkit autograder: refusing to grade: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
