"""Benchmark: how long a lab report takes (target: under 10 s for HTML + PDF of a lesson).

    python benchmarks/report.py [EXECUTED.ipynb ...]

Without arguments it renders a lesson-sized synthetic notebook (the test suite's sample notebook
plus ten more matplotlib figures, formulas, the lessons' numbered equations, tables and an 8 s
video like lesson 02's); pass executed lesson notebooks (e.g.
``labkit grade --keep`` output) to time real ones. Baseline: plain nbconvert with the ``lab``
template on the same notebook. Prints a table; the last line is one JSON object.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO))
TARGET_S = 10.0


# lesson 01's and 03's numbered equations: \underbrace, \tag, \mathbb, \Big, cases
EQUATIONS = [
    r"J(\theta) = \underbrace{-\frac1m\sum_{i=1}^m \big[y_i\log\hat y_i + (1-y_i)\log(1-\hat y_i)\big]}_{J_\text{data}}"
    r" \;+\; \underbrace{\frac{\lambda}{2m}\sum_j \theta_j^2}_{J_{L_2}} \tag{1}",
    r"Q^*(s,a) = \mathbb{E}_{s'}\Big[\,r + \gamma \max_{a'} Q^*(s',a') \;\Big|\; s,a\Big] \tag{2}",
    r"y = \begin{cases} r & \text{if } s' \text{ ends the game}\\ r + \gamma \max_{a'} Q(s',a';\theta^-)"
    r" & \text{otherwise}\end{cases} \tag{3}",
]


def clip_output():
    """A lesson-02-sized video output: 8 s at 25 frames/s, 320 x 240, as video_html embeds it."""
    import base64
    import os

    import numpy as np
    from nbformat.v4 import new_output

    from labkit.humanoid.sim import save_video

    rng = np.random.default_rng(0)
    frames = []
    for k in range(200):
        frame = np.full((240, 320, 3), 200, np.uint8)
        frame[::16] = 120  # a floor pattern, so the encoder has detail to code
        frame[60:180, (k + 20) % 280 : (k + 20) % 280 + 40] = rng.integers(150, 255, 3)
        frames.append(frame)
    with tempfile.TemporaryDirectory() as tmp:
        data = base64.b64encode(open(save_video(frames, os.path.join(tmp, "clip.mp4"), 25), "rb").read()).decode()
    return new_output(
        "display_data",
        data={
            "text/plain": "<HTML>",
            "text/html": (
                f'<video width="480" controls loop autoplay muted><source src="data:video/mp4;base64,{data}" '
                'type="video/mp4"></video>'
            ),
        },
    )


def lesson_sized_notebook():
    """The tests' sample notebook grown to a lesson's size: 11 figures, 30 formulas (three of
    them the lessons' numbered equations), tables, and an 8-second video."""
    from nbformat.v4 import new_code_cell, new_markdown_cell, new_output
    from test_report import figure_png, sample_notebook

    nb = sample_notebook()
    nb.cells.append(new_markdown_cell("## The equations\n\n" + "\n\n".join(f"$${e}$$" for e in EQUATIONS)))
    nb.cells.append(new_code_cell("video_html(clip.frames, fps=25)", outputs=[clip_output()]))
    for k in range(10):
        nb.cells.append(
            new_markdown_cell(
                f"## Experiment {k}\n\nWith $\\lambda_{k} = 10^{{-{k}}}$ the loss "
                "$\\frac{1}{N}\\sum_i \\ell(f_\\theta(x_i), y_i) + \\lambda \\|\\theta\\|^2$."
            )
        )
        rows = "".join(f"| {e} | {1 / (e + 1):.3f} |\n" for e in range(20))
        nb.cells.append(
            new_code_cell(
                f"ax.set_title('Run {k}')\nplt.show()\nprint(table)",
                outputs=[
                    new_output("display_data", data={"image/png": figure_png(f"Run {k}"), "text/plain": "<Figure>"}),
                    new_output("stream", name="stdout", text="| epoch | loss |\n|---|---|\n" + rows),
                ],
            )
        )
    return nb


REPEATS = 3  # commands are timed REPEATS times and the fastest kept: the machine is shared


def timed(fn, *args, **kw):
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return time.perf_counter() - t0, out


def best_of(cmd: list[str]) -> tuple[float | None, float | None]:
    """(fastest wall time, its CPU time: user+sys of the command and its children) over REPEATS
    runs; (None, None) if it fails. CPU time is the figure the machine's load disturbs least."""
    best = (None, None)
    for _ in range(REPEATS):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t, proc = timed(subprocess.run, cmd, capture_output=True, cwd=REPO)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            return None, None
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if best[0] is None or t < best[0]:
            best = (t, cpu)
    return best


def bench(path: Path, workdir: Path) -> dict:
    from nbconvert import HTMLExporter

    from labkit.report import find_chromium, render_html

    nb = nbformat.read(str(path), as_version=4)
    cold, html = timed(render_html, nb)
    warm, _ = timed(render_html, nb)
    base, _ = timed(lambda: HTMLExporter(template_name="lab").from_notebook_node(nb))
    # what a student waits for: the whole command, a fresh Python (imports) included
    cmd = [
        sys.executable,
        "-c",
        "import sys; from labkit.report import main; sys.exit(main(sys.argv[1:]))",
        str(path),
        "-o",
        str(workdir / f"{path.stem}.html"),
    ]
    cli_html, cpu_html = best_of(cmd)
    # baseline command: stock nbconvert to HTML (same imports, no report work, no PDF)
    cli_base, cpu_base = best_of(
        [sys.executable, "-m", "nbconvert", "--to", "html", "--output-dir", str(workdir / "plain"), str(path)]
    )
    cli_pdf, cpu_pdf = best_of(cmd + ["--pdf"]) if find_chromium() else (None, None)
    return {
        "notebook": path.name,
        "kB_html": len(html) // 1024,
        "render_cold_s": cold,
        "render_warm_s": warm,
        "nbconvert_lab_s": base,
        "cli_nbconvert_s": cli_base,
        "cli_html_s": cli_html,
        "cli_html_pdf_s": cli_pdf,
        "cpu_nbconvert_s": cpu_base,
        "cpu_html_s": cpu_html,
        "cpu_html_pdf_s": cpu_pdf,
    }


def main(argv: list[str]) -> None:
    import os

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths = [Path(a).resolve() for a in argv]
        if not paths:
            paths = [tmp / "lesson_sized.ipynb"]
            nbformat.write(lesson_sized_notebook(), str(paths[0]))
        rows = [bench(p, tmp) for p in paths]

    def fmt(x):
        return "   n/a" if x is None else f"{x:6.2f}"

    load = os.getloadavg()[0]
    print(
        f"labkit report timings (seconds, commands best of {REPEATS}; load average {load:.1f} on {os.cpu_count()} "
        f"CPUs; target < {TARGET_S:g} s)"
    )
    print("in-process: render_html (first call, then warm) vs nbconvert's lab HTMLExporter;")
    print("whole command (fresh Python): labkit report (HTML, HTML+PDF) vs `python -m nbconvert --to html`")
    head = ("notebook", "HTML kB", "render", "warm", "nbconv", "cmd html", "cmd +pdf", "cmd nbconv")
    print(f"{head[0]:<24}" + "".join(f"{h:>11}" for h in head[1:]))
    for r in rows:
        cells = [
            r["kB_html"],
            fmt(r["render_cold_s"]),
            fmt(r["render_warm_s"]),
            fmt(r["nbconvert_lab_s"]),
            fmt(r["cli_html_s"]),
            fmt(r["cli_html_pdf_s"]),
            fmt(r["cli_nbconvert_s"]),
        ]
        print(f"{r['notebook']:<24}" + "".join(f"{c:>11}" for c in cells))
        cpu = [fmt(r["cpu_html_s"]), fmt(r["cpu_html_pdf_s"]), fmt(r["cpu_nbconvert_s"])]
        print(f"{'  CPU s of the commands':<24}" + " " * 44 + "".join(f"{c:>11}" for c in cpu))
    worst = max((r["cli_html_pdf_s"] or r["cli_html_s"] or float("inf")) for r in rows)
    print(
        json.dumps(
            {
                "report_cli_html_pdf_s": round(worst, 2),
                "render_html_cold_s": round(max(r["render_cold_s"] for r in rows), 3),
                "render_html_warm_s": round(max(r["render_warm_s"] for r in rows), 3),
                "baseline_nbconvert_lab_s": round(max(r["nbconvert_lab_s"] for r in rows), 3),
                "baseline_cmd_nbconvert_html_s": round(max(r["cli_nbconvert_s"] or float("inf") for r in rows), 2),
                "report_cli_html_pdf_cpu_s": round(max(r["cpu_html_pdf_s"] or r["cpu_html_s"] or 0 for r in rows), 2),
                "pdf": all(r["cli_html_pdf_s"] is not None for r in rows),
                "target_s": TARGET_S,
                "under_target": worst < TARGET_S,
                "load_avg": round(load, 1),
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1:])
