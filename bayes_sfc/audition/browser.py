"""Headless Chromium for the audition page: DOM after the page's scripts ran, and screenshots.

Debian's ``chromium`` runs headless as root with ``--headless --no-sandbox
--disable-gpu``; ``--virtual-time-budget`` lets the page's scripts (and media
metadata loading) run before ``--dump-dom`` prints the DOM or ``--screenshot``
writes a PNG.  :func:`find_chromium` returns ``None`` when no browser is
installed (tests skip then).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

__all__ = ["find_chromium", "dump_dom", "screenshot", "media_durations"]

_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--mute-audio",
          "--no-first-run", "--disable-dev-shm-usage"]


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome binary on ``PATH``, or None.

    Examples
    --------
    >>> p = find_chromium()
    >>> p is None or Path(p).name.startswith(("chrom", "google"))
    True
    """
    for n in _NAMES:
        p = shutil.which(n)
        if p:
            return p
    return None


def _url(page) -> str:
    page = str(page)
    return page if re.match(r"^[a-z]+://", page) else Path(page).resolve().as_uri()


def _run(args, timeout):
    exe = find_chromium()
    if exe is None:
        raise RuntimeError("no chromium on PATH (apt-get install chromium)")
    return subprocess.run([exe, *_FLAGS, *args], capture_output=True, text=True, timeout=timeout)


def dump_dom(page, *, budget_ms: int = 5000, timeout: float = 120.0) -> str:
    """The DOM of ``page`` (a path or URL) after ``budget_ms`` of virtual time."""
    r = _run([f"--virtual-time-budget={budget_ms}", "--dump-dom", _url(page)], timeout)
    if r.returncode != 0 or not r.stdout.strip():
        raise RuntimeError(f"chromium --dump-dom failed (status {r.returncode}): {r.stderr.strip()[-300:]}")
    return r.stdout


def screenshot(page, png, *, width: int = 1280, height: int = 1400, budget_ms: int = 5000,
               timeout: float = 120.0) -> Path:
    """Write a PNG screenshot of ``page`` (``width`` × ``height`` pixels)."""
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    r = _run([f"--virtual-time-budget={budget_ms}", f"--window-size={width},{height}", f"--screenshot={png}",
              _url(page)], timeout)
    if r.returncode != 0 or not png.is_file():
        raise RuntimeError(f"chromium --screenshot failed (status {r.returncode}): {r.stderr.strip()[-300:]}")
    return png


class _Media(HTMLParser):
    def __init__(self):
        super().__init__()
        self.items, self.body = [], {}

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in ("audio", "video"):
            self.items.append({"kind": tag, "src": a.get("data-src") or a.get("src"),
                               "duration": a.get("data-duration"), "error": a.get("data-error")})
        elif tag == "body":
            self.body = a


def media_durations(dom: str) -> tuple[list[dict], str | None]:
    """Every ``<audio>``/``<video>`` of a dumped DOM with the duration its page recorded, and ``body[data-media]``.

    Examples
    --------
    >>> media_durations('<body data-media="1/1"><audio data-src="a.wav" data-duration="1.5"></audio></body>')
    ([{'kind': 'audio', 'src': 'a.wav', 'duration': 1.5, 'error': None}], '1/1')
    """
    p = _Media()
    p.feed(dom)
    for it in p.items:
        d = it["duration"]
        try:
            it["duration"] = None if d is None else json.loads(d) if d not in ("NaN", "Infinity") else float(d)
        except ValueError:
            it["duration"] = float("nan")
    return p.items, p.body.get("data-media")
