"""The ``labkit`` command (also ``python -m labkit``): release, grade, report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _root() -> Path:
    from labkit.registry import course_root

    return course_root()


def cmd_release(args) -> int:
    from labkit.release import release

    try:
        return release(Path(args.root or _root()), check=args.check, bundle=args.bundle)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 1


def cmd_grade(args) -> int:
    from labkit.grader.pipeline import grade_records
    from labkit.grader.records.summary import summary
    from labkit.grader.sandboxed.limits import Limits

    missing = [p for p in args.paths if not Path(p).exists()]
    if missing:
        print(f"labkit grade: no such file or folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    on_cluster = bool(args.dask) and not args.dask.startswith("local:")  # its workers check their own sandbox
    if not on_cluster:  # no silent weak mode, never a kernel as root: say what is wrong and the fix
        from labkit.grader.backends import pool as worker
        from labkit.grader.backends import uid_slots
        from labkit.grader.sandboxed.sandbox import Unavailable, check
        from labkit.registry import course_root

        try:
            from labkit.grader.sandboxed.which_labkit import check_same_labkit

            check_same_labkit()  # the kernels import the interpreter's labkit, not PYTHONPATH's
            if not args.no_sandbox:
                check()
            mask = worker._mask(Path(args.root or course_root()), Path(args.output))
            uid_slots.preflight(Limits(sandbox=not args.no_sandbox), mask)  # a kernel started as the grading uid
        except Unavailable as exc:
            print(f"labkit grade: {exc}", file=sys.stderr)
            return 2
    try:
        results = grade_records(
            args.paths,
            Path(args.output),
            jobs_n=args.jobs,
            seed=args.seed,
            root=args.root,
            limits=Limits(sandbox=not args.no_sandbox, experiments=args.run_experiments),
            keep=args.keep,
            progress=not args.quiet,
            dask=args.dask,
            hide_names=args.hide_names,
            also_seeds=_seeds(args.also_seeds),
        )
    except (FileNotFoundError, RuntimeError, ValueError) as exc:  # instructor-side: missing or broken solution,
        # --dask, a bad row of OUT/manual.csv (nothing was written)
        print(f"labkit grade: {exc}", file=sys.stderr)
        return 2
    print(summary(results))
    from labkit.grader.records.manual_scores import summary as manual_summary

    out, counts = Path(args.output), manual_summary(results)
    extra = ", lms.csv" if (out / "lms.csv").exists() else ""
    print(f"wrote {out / 'grades.csv'}, results/, feedback/, summary.html{extra}")
    if args.also_seeds:
        import csv

        moved = [r for r in csv.DictReader((out / "seeds.csv").open()) if r["same"] == "no"]
        print(
            f"seeds.csv: {len(moved)} graded exercise(s) whose points move with the seed"
            + "".join(f"\n  {r['student']} {r['exercise']}" for r in moved[:20])
        )
    if counts["answers"]:
        print(
            f"written answers: {counts['scored']} of {counts['answers']} scored; read them in {out / 'answers'}/, "
            f"score them in {out / 'manual.csv'}, then run this command again"
        )
    return 0


def _seeds(text) -> tuple:
    try:
        return tuple(int(t) for t in (text or "").split(",") if t.strip())
    except ValueError:
        raise SystemExit(f"labkit grade: --also-seeds takes whole numbers separated by commas, not {text!r}") from None


def cmd_gradescope(args) -> int:
    from labkit.grader.backends.gradescope import build, try_zip

    if args.try_zip:  # the positionals are notebooks to grade in the built image
        if args.output or args.seed is not None:
            print(
                "labkit gradescope --try: -o and --seed are for building a zip; --try tests a built one",
                file=sys.stderr,
            )
            return 2
        try:
            return try_zip(args.try_zip, [Path(n) for n in args.lessons], keep=args.keep, scratch_in=args.scratch)
        except (PermissionError, ValueError) as exc:  # not root; no such zip or notebook
            print(f"labkit gradescope --try: {exc}", file=sys.stderr)
            return 2
    if not args.lessons or not args.output or args.keep or args.scratch:
        print(
            "labkit gradescope: name the LESSON(s) and the zip to write (-o autograder.zip), "
            "or --try ZIP [NOTEBOOK...] (--keep, --scratch) to test a zip as Gradescope builds it",
            file=sys.stderr,
        )
        return 2
    try:
        config = build(args.lessons, Path(args.output), seed=args.seed, root=args.root)
    except (LookupError, FileNotFoundError, RuntimeError) as exc:  # no such lesson; a broken solution
        print(f"labkit gradescope: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.output}: {', '.join(config['lessons'])}, seed {config['seed']} (docs/gradescope.md)")
    return 0


def cmd_new(args) -> int:
    from labkit.registry import course_root
    from labkit.scaffold import new

    root = Path(args.root or course_root())
    try:
        written = new(args.lesson, root, args.title)
    except ValueError as exc:
        print(f"labkit new: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path.relative_to(root)}")
    print(f"next: fill in the lesson, then `labkit author {args.lesson[:2]}` (docs/authoring.md)")
    return 0


def cmd_author(args) -> int:
    from labkit.author import author, table
    from labkit.registry import STEMS, course_root

    stems = [s for s in STEMS if s == args.lesson or s[:2] == args.lesson]
    if len(stems) != 1:
        print(f"labkit author: no lesson {args.lesson!r} (one of {', '.join(STEMS)})", file=sys.stderr)
        return 2
    out = Path(args.out or f"out/author-{stems[0]}")
    steps = author(stems[0], Path(args.root or course_root()), out.resolve(), args.jobs, n_mutants=args.mutants)
    print(table(steps))
    return 0 if all(s.ok for s in steps) else 1


def cmd_report(args) -> int:
    from labkit import report

    argv = (
        [args.notebook]
        + (["--student", args.student] if args.student is not None else [])
        + (["-o", args.output] if args.output else [])
        + (["--pdf"] if args.pdf else [])
        + (["--no-code"] if args.no_code else [])
    )
    return report.main(argv) or 0


def cmd_mutants(args) -> int:
    from labkit.mutants.run import run

    lesson = args.lesson
    if lesson not in _stems():
        matches = [s for s in _stems() if s.startswith(lesson)]
        if len(matches) != 1:
            print(f"labkit mutants: no lesson {lesson!r} (lessons: {', '.join(_stems())})", file=sys.stderr)
            return 2
        lesson = matches[0]
    out = Path(args.output or f"mutants-{lesson}")
    try:
        data = run(
            lesson,
            out,
            jobs=args.jobs,
            max_per_exercise=args.max,
            seed=args.seed,
            root=args.root,
            progress=not args.quiet,
            sample=args.sample,
        )
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"labkit mutants: {exc}", file=sys.stderr)
        return 2
    for t in data["table"]:
        share = "—" if t["share_killed"] is None else f"{100 * t['share_killed']:.0f} %"
        print(
            f"{t['exercise']:28s} made {t['made']:3d}  equivalent {t['equivalent']:3d}  killed {t['killed']:3d}  "
            f"survived {t['survived']:3d}  {share}"
        )
    print(f"{data['killed']}/{data['counted']} killed, {len(data['cascades'])} cascades; report: {out / 'mutants.md'}")
    return 1 if data["cascades"] else 0


# The optional extras (pyproject.toml) a command needs, with the modules that show each is installed:
# a missing one is named with its pip command and the command exits 2, never with a traceback.
EXTRAS = {
    "grader": ("nbclient", "jupyter_client"),
    "reports": ("nbconvert", "latex2mathml"),
    "dask": ("dask", "distributed"),
    "atari": ("ale_py",),
}
NEEDS = {
    "grade": ("grader", "reports"),  # reports: the feedback pages
    "mutants": ("grader", "reports"),
    "gradescope": ("grader",),
    "report": ("reports",),
}


def _importable(name: str) -> bool:
    if name in sys.modules:
        return sys.modules[name] is not None  # None: its import is blocked
    import importlib.util

    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def missing_extras(args) -> list[str]:
    """The extras the command of ``args`` needs and this installation lacks."""
    needs = list(NEEDS.get(args.cmd, ()))
    if getattr(args, "dask", None):
        needs.append("dask")
    return [extra for extra in needs if not all(_importable(m) for m in EXTRAS[extra])]


def _install_hint(cmd: str, extras: list[str], module: str | None = None) -> str:
    what = f"the Python package {module!r}" if module else "optional packages"
    return (
        f"labkit {cmd}: this command needs {what}, which this installation lacks. Install them with\n"
        f'  pip install "labkit[{",".join(extras)}]"\n'
        "(in a course folder: pip install -r environment.txt installs everything)"
    )


def _stems() -> tuple:
    from labkit.registry import STEMS

    return STEMS


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="labkit", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("release", help="regenerate lessons/ from solutions/")
    r.add_argument("--check", action="store_true", help="exit 1 if lessons/ drifted from solutions/")
    r.add_argument("--bundle", type=Path, help="also write what students receive into this folder")
    r.add_argument("--root", help="course folder (default: the one labkit is installed from)")
    r.set_defaults(fn=cmd_release)
    g = sub.add_parser("grade", help="grade notebooks (files or folders) into OUT")
    g.add_argument("paths", nargs="+", help="notebooks, folders, or a zip downloaded from Canvas or Moodle")
    g.add_argument("-o", "--output", required=True, help="output folder (grades.csv, results/, feedback/)")
    g.add_argument("-j", "--jobs", type=int, default=1, help="kernels in parallel")
    g.add_argument("--seed", type=int, help="seed of the hidden checks' inputs (default: chosen once per OUT)")
    g.add_argument(
        "--also-seeds",
        metavar="S,S",
        help="also redraw every probe under these run seeds (the "
        "notebook runs once) and write OUT/seeds.csv: which exercises' points move with the draw",
    )
    g.add_argument("--keep", action="store_true", help="keep executed notebooks in OUT/executed/")
    g.add_argument(
        "--run-experiments",
        action="store_true",
        help="run every cell; by default a cell the solution tags 'experiment' is left out when the submission "
        "has it unchanged and nothing graded reads what it defines (docs/instructor.md)",
    )
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.add_argument("--root", help="course folder (default: the one labkit is installed from)")
    g.add_argument(
        "--no-sandbox",
        action="store_true",
        help="run kernels without bubblewrap (only where the "
        "machine itself is the sandbox, e.g. a one-submission container); recorded in grader.log and "
        "on every feedback page",
    )
    g.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run the jobs on a Dask scheduler (tcp://host:8786), or on "
        "local:N, a LocalCluster of N processes here (docs/cluster.md)",
    )
    g.add_argument(
        "--hide-names",
        action="store_true",
        help="the written-answer pages (OUT/answers/) show 'answer 7', not the student id, to score without names",
    )
    g.set_defaults(fn=cmd_grade)
    gs = sub.add_parser("gradescope", help="build a Gradescope autograder zip for LESSON(s), or --try one")
    gs.add_argument(
        "lessons",
        nargs="*",
        metavar="LESSON",
        help="lesson stem, e.g. 01_l2_regularization; "
        "with --try: the notebooks to grade (default: the zip's lessons' solutions/ and lessons/ "
        "notebooks of the course clone here)",
    )
    gs.add_argument("-o", "--output", help="the zip to write, e.g. autograder.zip")
    gs.add_argument(
        "--try",
        dest="try_zip",
        metavar="ZIP",
        type=Path,
        help="as root (a container or a scratch VM): "
        "build ZIP's image as Gradescope does (its setup.sh, as shipped, in a scratch AUTOGRADER_ROOT "
        "under /var/tmp), then grade each notebook with its run_autograder and print the results",
    )
    gs.add_argument("--keep", action="store_true", help="with --try: keep the scratch AUTOGRADER_ROOT")
    gs.add_argument(
        "--scratch",
        type=Path,
        metavar="DIR",
        help="with --try: make the scratch AUTOGRADER_ROOT in "
        "DIR (default /var/tmp; not /tmp or /dev/shm, which the kernel's sandbox replaces)",
    )
    gs.add_argument("--seed", type=int, help="seed of the hidden checks' inputs (default: chosen now, kept in the zip)")
    gs.add_argument("--root", help="course folder (default: the one labkit is installed from)")
    gs.set_defaults(fn=cmd_gradescope)
    nw = sub.add_parser("new", help="write a new lesson NN_name that already releases and grades (docs/authoring.md)")
    nw.add_argument("lesson", help="the lesson's stem: two digits, an underscore, snake_case (07_value_iteration)")
    nw.add_argument("--title", help="its title (default: from the stem)")
    nw.add_argument("--root", help="course folder (default: the one labkit is installed from)")
    nw.set_defaults(fn=cmd_new)
    au = sub.add_parser(
        "author", help="release, grade LESSON's solution, student version, mistakes (3 seeds) and mutants: one table"
    )
    au.add_argument("lesson", help="the lesson's number or stem (07 or 07_value_iteration)")
    au.add_argument("-o", "--out", help="where the run goes (default out/author-<lesson>)")
    au.add_argument("-j", "--jobs", type=int, default=2, help="parallel kernels (default 2)")
    au.add_argument("--mutants", type=int, default=3, help="how many mutants to sample (default 3)")
    au.add_argument("--root", help="course folder (default: the one labkit is installed from)")
    au.set_defaults(fn=cmd_author)
    mu = sub.add_parser("mutants", help="grade mutants of LESSON's solution: how much wrong code its checks catch")
    mu.add_argument("lesson", metavar="LESSON", help="lesson stem or its number, e.g. 01")
    mu.add_argument("-o", "--output", help="output folder (default: mutants-LESSON)")
    mu.add_argument("-j", "--jobs", type=int, default=2, help="kernels in parallel")
    mu.add_argument("--max", type=int, help="at most this many mutants per exercise (a seeded sample)")
    mu.add_argument("--seed", type=int, default=0, help="seed of the sample and of the hidden checks' inputs")
    mu.add_argument(
        "--sample",
        type=int,
        metavar="N",
        help="at most N mutants of the whole lesson (a seeded "
        "sample, after --max; CI grades --sample 1 --seed 0 of every lesson)",
    )
    mu.add_argument("--root", help="course folder (default: the one labkit is installed from)")
    mu.add_argument("--quiet", action="store_true", help="no progress bars")
    mu.set_defaults(fn=cmd_mutants)
    rep = sub.add_parser("report", help="a lab report (HTML, optionally PDF) from a notebook")
    rep.add_argument("notebook")
    rep.add_argument("--student", metavar="NAME", help="your name on the report (saved in the notebook: give it once)")
    rep.add_argument("-o", "--output")
    rep.add_argument("--pdf", action="store_true")
    rep.add_argument("--no-code", action="store_true", help="fold all code cells")
    rep.set_defaults(fn=cmd_report)
    args = p.parse_args(argv)
    lacking = missing_extras(args)
    if lacking:
        print(_install_hint(args.cmd, lacking), file=sys.stderr)
        return 2
    try:
        return args.fn(args)
    except ModuleNotFoundError as exc:  # an optional package found missing only now: still no traceback
        top = (exc.name or "").split(".")[0]
        if top in ("", "labkit"):
            raise  # labkit's own module: a bug, not an installation to fix
        extras = [e for e, modules in EXTRAS.items() if top in modules] or ["dev"]
        print(_install_hint(args.cmd, extras, exc.name), file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
