"""Lab reports: an executed lesson notebook -> a self-contained HTML (and PDF) lab report.

* :func:`render_html` — notebook node -> HTML string; the grader's feedback passes ``verdicts``.
* :func:`write_report` — notebook file -> ``.html`` (and ``.pdf`` via headless Chromium).
* :func:`main` — ``labkit report NOTEBOOK [-o FILE] [--pdf] [--no-code]``.

Rendering goes through nbconvert with the template folder ``templates/labkit`` (it extends
nbconvert's ``lab`` template) and standard cell tags (``remove-cell``, ``remove-input``,
``remove-output``), so plain ``jupyter nbconvert`` gives a clean report too; see docs/reports.md.
"""

from labkit.report.cli import main, write_report
from labkit.report.pdf import PdfBackendMissing, find_chromium
from labkit.report.render import render_html

__all__ = ["render_html", "write_report", "main", "find_chromium", "PdfBackendMissing"]
