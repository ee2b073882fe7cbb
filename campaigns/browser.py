"""Check a report in a real browser: headless Chromium loads it, every image decodes, nothing
links outside the report's folder, and a screenshot is written next to it.

Chromium is Debian's ``chromium`` package (``.ci/run`` installs it when missing). The image
check runs in the browser itself: a copy of the page with a small script is loaded from the same
folder (so relative image paths resolve as in the report), the script records after the load
event how many images there are and which did not decode (``naturalWidth == 0``), and Chromium's
``--dump-dom`` returns the page with that record. The copy is removed afterwards; the report
itself carries no script.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

from .errors import CampaignError

__all__ = ["find_chromium", "links_of", "check_report"]

_PROBE = """<script>window.addEventListener('load', function () {
  var im = document.images, bad = [];
  for (var i = 0; i < im.length; i++) {
    if (!im[i].complete || im[i].naturalWidth === 0) bad.push(im[i].getAttribute('src'));
  }
  var d = document.createElement('div'); d.id = 'chicane-probe';
  d.setAttribute('data-images', String(im.length));
  d.setAttribute('data-broken', bad.join('|'));
  document.body.appendChild(d);
});</script>"""


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        for key, value in attrs:
            if key in ("src", "href") and value is not None:
                self.links.append(value)


def links_of(page: Path) -> list[str]:
    """Every ``src`` and ``href`` of the page."""
    parser = _Links()
    parser.feed(Path(page).read_text())
    return parser.links


def _outside(link: str, folder: Path) -> bool:
    if link.startswith("#"):
        return False
    url = urlparse(link)
    if url.scheme or url.netloc or link.startswith("/"):
        return True
    target = (folder / unquote(url.path)).resolve()
    return not target.is_relative_to(folder.resolve())


def _run(cmd: list[str], timeout: float) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise CampaignError(f"chromium did not finish within {timeout:g} s: {' '.join(cmd)}"
                            ) from None


def check_report(page, *, chromium: str | None = None, timeout: float = 120.0) -> dict:
    """Load ``page`` in headless Chromium; returns ``images`` (count), ``broken`` (the images
    that did not load), ``outside`` (links leaving the report folder) and ``screenshot``."""
    page = Path(page).resolve()
    if not page.is_file():
        raise CampaignError(f"report {str(page)!r} does not exist")
    chromium = chromium or find_chromium()
    if chromium is None:
        raise CampaignError("no Chromium found (Debian: apt-get install chromium)")
    folder = page.parent
    outside = [link for link in links_of(page) if _outside(link, folder)]
    probe = folder / f".{page.stem}.browser-check.html"
    html = page.read_text()
    probe.write_text(html.replace("</body>", _PROBE + "</body>") if "</body>" in html
                     else html + _PROBE)
    screenshot = folder / "screenshot.png"
    try:
        with tempfile.TemporaryDirectory(prefix="chicane-chromium-") as profile:
            common = [chromium, "--headless", "--no-sandbox", "--disable-gpu",
                      "--no-first-run", "--disable-dev-shm-usage",
                      f"--user-data-dir={profile}", "--virtual-time-budget=10000"]
            dom = _run(common + ["--dump-dom", probe.as_uri()], timeout)
            shot = _run(common + ["--hide-scrollbars", "--window-size=1200,2400",
                                  f"--screenshot={screenshot}", page.as_uri()], timeout)
    finally:
        probe.unlink(missing_ok=True)
    m = re.search(r'id="chicane-probe"[^>]*data-images="(\d+)"[^>]*data-broken="([^"]*)"',
                  dom.stdout) or re.search(
        r'data-images="(\d+)"[^>]*data-broken="([^"]*)"[^>]*id="chicane-probe"', dom.stdout)
    if m is None:
        raise CampaignError(f"chromium did not run the report's image check (exit "
                            f"{dom.returncode}): {dom.stderr.strip().splitlines()[-1:]}")
    broken = [b for b in m.group(2).split("|") if b]
    if shot.returncode != 0 or not screenshot.is_file():
        raise CampaignError(f"chromium wrote no screenshot (exit {shot.returncode}): "
                            f"{shot.stderr.strip().splitlines()[-1:]}")
    return {"images": int(m.group(1)), "broken": broken, "outside": outside,
            "screenshot": screenshot}
