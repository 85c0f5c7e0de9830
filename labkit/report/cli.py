"""``labkit report NOTEBOOK [--student NAME] [-o FILE] [--pdf] [--no-code]``: write a student's lab report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat

from labkit import contract
from labkit.report import pdf as pdf_backend
from labkit.report.render import render


def student_name(nb) -> str | None:
    """The name the report shows: ``metadata.labkit.student`` (what the grader's feedback page reads too)."""
    name = contract.meta(nb).get("student")
    return name.strip() if isinstance(name, str) and name.strip() else None


def set_student(path, name: str) -> None:
    """Write ``name`` into the notebook file's ``metadata.labkit.student`` (everything else kept as it is);
    a no-op when it is already there. Atomic: the notebook is never left half written."""
    path = Path(path)
    name = " ".join(str(name).split())
    if not name:
        raise ValueError("the student name is empty")
    nb = nbformat.read(str(path), as_version=4)
    if not isinstance(nb.metadata.get("labkit"), dict):
        nb.metadata["labkit"] = {}
    if nb.metadata["labkit"].get("student") == name:
        return
    nb.metadata["labkit"]["student"] = name
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(contract.dumps(nb), encoding="utf-8")
    tmp.replace(path)


def write_report(path, out=None, *, pdf=False, show_code=True, student=None) -> list[Path]:
    """Render the (already executed) notebook at ``path`` to HTML, and with ``pdf=True`` also to
    PDF next to it. The notebook is read, never executed; ``student`` (a name) is first saved in it
    (:func:`set_student`), so later reports and the grader's feedback page show it too. Returns the paths
    written: the HTML always; the PDF only when the backend exists and succeeded (else a message on
    stderr saying what to install)."""
    path = Path(path)
    if student is not None:
        set_student(path, student)
    nb = nbformat.read(str(path), as_version=4)
    html_path = Path(out) if out else path.with_suffix(".html")
    if html_path.suffix.lower() == ".pdf":  # `-o report.pdf` means: the PDF goes there
        html_path, pdf = html_path.with_suffix(".html"), True
    resources = {"metadata": {"path": str(path.parent.resolve()), "name": path.stem}}
    body = render(nb, show_code=show_code, resources=resources)
    html_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = html_path.with_name(html_path.name + ".tmp")
    tmp.write_text(body, encoding="utf-8")
    tmp.replace(html_path)  # atomic: a killed run never leaves half a report
    written = [html_path]
    if pdf:
        pdf_path = html_path.with_suffix(".pdf")
        try:
            written.append(pdf_backend.html_to_pdf(html_path, pdf_path))
        except pdf_backend.PdfBackendMissing as exc:
            print(f"labkit report: no PDF written.\n{exc}\nThe HTML report is at {html_path}", file=sys.stderr)
        except (RuntimeError, OSError, TimeoutError) as exc:
            print(f"labkit report: PDF export failed: {exc}\nThe HTML report is at {html_path}", file=sys.stderr)
    return written


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="labkit report",
        description="Write a lab report (self-contained HTML, optionally PDF) from an executed notebook. "
        "Run all cells and save the notebook first: the report shows the saved outputs.",
    )
    parser.add_argument("notebook", help="the executed .ipynb")
    parser.add_argument(
        "--student",
        metavar="NAME",
        help='your name on the report, e.g. --student "Ada Lovelace (al123)"; saved in the notebook '
        "(metadata.labkit.student), so you give it once",
    )
    parser.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        help="HTML file to write (default: the notebook's name with .html); a .pdf name implies --pdf",
    )
    parser.add_argument("--pdf", action="store_true", help="also write a PDF next to the HTML (needs Chromium)")
    parser.add_argument("--no-code", action="store_true", help="fold all code into collapsed sections")
    return parser


def main(argv=None) -> int:
    """Entry point of ``labkit report``; exit 0 when everything asked for was written, 1 when the
    PDF could not be made (the HTML still is), 2 on a bad notebook."""
    args = build_parser().parse_args(argv)
    if args.student is not None and not args.student.strip():
        print('labkit report: --student needs your name, e.g. --student "Ada Lovelace"', file=sys.stderr)
        return 2
    try:
        written = write_report(
            args.notebook, args.output, pdf=args.pdf, show_code=not args.no_code, student=args.student
        )
        named = student_name(nbformat.read(args.notebook, as_version=4))
    except (OSError, nbformat.reader.NotJSONError, nbformat.validator.ValidationError, ValueError) as exc:
        print(f"labkit report: cannot read {args.notebook}: {exc}", file=sys.stderr)
        return 2
    for p in written:
        print(p)
    if args.student is not None:
        print(
            f"labkit report: saved the name {named!r} in {args.notebook}. If the notebook is open in JupyterLab, "
            "reload it (File > Reload Notebook from Disk) before you edit it again.",
            file=sys.stderr,
        )
    elif named is None:
        print(
            "labkit report: the report has no student name. Add it (once): "
            f'labkit report {args.notebook} --student "Your Name"',
            file=sys.stderr,
        )
    wants_pdf = args.pdf or (args.output or "").lower().endswith(".pdf")
    return 1 if wants_pdf and not any(p.suffix == ".pdf" for p in written) else 0
