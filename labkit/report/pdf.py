"""HTML -> PDF (and screenshots) with headless Chromium, the report's one PDF backend.

Chromium prints exactly what a browser shows, so the PDF matches the HTML report; it installs
from Debian (``apt-get install chromium``) and from every desktop OS (Chrome/Chromium/Edge).
``LABKIT_CHROMIUM`` points at a browser binary that is not on PATH.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome", "microsoft-edge", "msedge")
_KNOWN_PATHS = (
    "/Applications/Google Chrome.app/Contents/MacOS/Google Chrome",
    "/Applications/Chromium.app/Contents/MacOS/Chromium",
    "/Applications/Microsoft Edge.app/Contents/MacOS/Microsoft Edge",
    r"C:\Program Files\Google\Chrome\Application\chrome.exe",
    r"C:\Program Files (x86)\Google\Chrome\Application\chrome.exe",
    r"C:\Program Files (x86)\Microsoft\Edge\Application\msedge.exe",
)
INSTALL_HINT = (
    "PDF export needs Chromium (or Google Chrome / Microsoft Edge). Install it:\n"
    "  Debian/Ubuntu:  sudo apt-get install chromium\n"
    "  macOS:          brew install --cask chromium   (or install Google Chrome)\n"
    "  Windows:        install Google Chrome or use the Microsoft Edge that ships with Windows\n"
    "or set LABKIT_CHROMIUM=/path/to/the/browser. You can also open the HTML report in any\n"
    "browser and print it to PDF."
)
TIMEOUT_S = 120


class PdfBackendMissing(RuntimeError):
    """No Chromium-family browser was found; the message says what to install."""


def find_chromium() -> str | None:
    """Path of a Chromium-family browser, or None."""
    env = os.environ.get("LABKIT_CHROMIUM")
    if env:
        return env if Path(env).exists() or shutil.which(env) else None
    for name in _NAMES:
        found = shutil.which(name)
        if found:
            return found
    return next((p for p in _KNOWN_PATHS if Path(p).exists()), None)


def _run_headless(args: list[str], target: Path) -> None:
    browser = find_chromium()
    if browser is None:
        raise PdfBackendMissing(INSTALL_HINT)
    with tempfile.TemporaryDirectory(prefix="labkit-chromium-") as profile:
        cmd = [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",  # containers have a tiny /dev/shm
            f"--user-data-dir={profile}",
            *args,
        ]
        target.unlink(missing_ok=True)
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S, stdin=subprocess.DEVNULL)
    if not target.exists() or target.stat().st_size == 0:
        tail = "\n".join((proc.stderr or "").strip().splitlines()[-5:])
        raise RuntimeError(f"{Path(browser).name} exited {proc.returncode} without writing {target}:\n{tail}")


def html_to_pdf(html_path: str | Path, pdf_path: str | Path) -> Path:
    """Print an HTML file to PDF (A4, the report's print CSS, no browser header/footer)."""
    html_path, pdf_path = Path(html_path).resolve(), Path(pdf_path).resolve()
    _run_headless(["--no-pdf-header-footer", f"--print-to-pdf={pdf_path}", html_path.as_uri()], pdf_path)
    return pdf_path


def screenshot(html_path: str | Path, png_path: str | Path, width: int = 1100, height: int = 1600) -> Path:
    """A PNG of the top ``width`` × ``height`` pixels of an HTML file as a browser shows it."""
    html_path, png_path = Path(html_path).resolve(), Path(png_path).resolve()
    _run_headless(
        ["--hide-scrollbars", f"--window-size={width},{height}", f"--screenshot={png_path}", html_path.as_uri()],
        png_path,
    )
    return png_path
