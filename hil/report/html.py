"""report.html: the Markdown report as one self-contained page (inline CSS, plots inlined as base64 PNG,
no script or font from the network), for a browser or CI's artifact viewer.

It is rendered from report.md itself (markdown-it, which rich already brings), so the two always hold the
same content -- whatever section a run or a sweep adds to report.md is in the page too; only the look
differs: the verdict as a coloured banner, PASS/FAIL cells coloured, wide tables scrolling, and the run's
scenario.yaml folded in at the end (report.md has it beside it; the page stands alone). A few lines of
script record, on the page, whether every image decoded, any script error and when the page had loaded
(``data-images-loaded``, ``data-errors``, ``data-loaded-ms`` on <html>), which the browser test reads back.
"""

from __future__ import annotations

import base64
import html
import re
from os import PathLike
from pathlib import Path

from markdown_it import MarkdownIt

_CSS = """
:root { color-scheme: light; --pass: #1a7f37; --fail: #cf222e; --warn: #9a6700; --line: #d0d7de; }
body { font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; max-width: 1100px;
       margin: 1.5rem auto; padding: 0 1rem; color: #1f2328; }
h1 { font-size: 1.6rem; margin-bottom: .4rem; }
h2 { border-bottom: 1px solid var(--line); padding-bottom: .2rem; margin-top: 2rem; }
h3 { font-size: 1.05rem; margin-top: 1.4rem; }
table { border-collapse: collapse; display: block; overflow-x: auto; margin: .6rem 0; }
th, td { border: 1px solid var(--line); padding: .25rem .6rem; text-align: left; vertical-align: top; }
th { background: #f6f8fa; }
tr:nth-child(even) td { background: #fbfcfd; }
td.pass { color: var(--pass); font-weight: 600; }
td.fail { color: var(--fail); font-weight: 600; }
td.unevaluable { color: var(--warn); font-weight: 600; }
code { background: #f6f8fa; padding: .05rem .3rem; border-radius: 4px; font-size: 90%; }
pre { background: #f6f8fa; padding: .6rem; border-radius: 6px; overflow-x: auto; }
img { max-width: 100%; height: auto; border: 1px solid var(--line); border-radius: 4px; }
.verdict { font-size: 1.15rem; padding: .6rem 1rem; border-radius: 6px; border: 1px solid; }
.verdict.passed { background: #dafbe1; border-color: var(--pass); }
.verdict.failed, .verdict.error { background: #ffebe9; border-color: var(--fail); }
footer { margin-top: 3rem; color: #656d76; font-size: .85rem; }
"""

# Records, on <html>, how many images decoded (naturalWidth > 0) and any script error.
_SCRIPT = """
(function () {
  var root = document.documentElement, errors = [];
  window.addEventListener("error", function (e) { errors.push(String(e.message)); root.dataset.errors = errors.join("; "); });
  function count() {
    var imgs = Array.prototype.slice.call(document.images);
    root.dataset.imagesTotal = imgs.length;
    root.dataset.imagesLoaded = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
    root.dataset.loadedMs = Math.round(performance.now());  // from navigation start: parse, decode, layout
  }
  window.addEventListener("load", count);
  document.addEventListener("DOMContentLoaded", count);
})();
"""

_VERDICT_CLASS = (("Result: PASSED", "passed"), ("Result: FAILED", "failed"), ("Result: ERROR", "error"),
                  ("Result: INTERRUPTED", "error"))


def _inline_images(tokens, folder: Path) -> None:
    """Every image the Markdown links relative to its folder, as a data: URI (the page stands alone)."""
    for tok in tokens:
        for child in tok.children or ():
            if child.type != "image":
                continue
            src = child.attrGet("src") or ""
            if src.startswith(("data:", "http:", "https:")):
                continue
            path = folder / src
            if path.is_file():
                mime = "image/svg+xml" if path.suffix == ".svg" else "image/png"
                child.attrSet("src", f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode()}")


def _mark_verdicts(body: str) -> str:
    """PASS / FAIL cells and the verdict paragraph get classes for their colour."""
    body = re.sub(r"<td>(?:<strong>)?(PASS|FAIL|NOT EVALUABLE)(?:</strong>)?</td>",
                  lambda m: f'<td class="{ {"PASS": "pass", "FAIL": "fail"}.get(m.group(1), "unevaluable")}">'
                            f"{m.group(1)}</td>", body)
    first = body.find("<p>")
    if first >= 0:
        para = body[first:body.find("</p>", first)]
        cls = next((c for text, c in _VERDICT_CLASS if text in para), None)
        if cls is None and re.search(r"<strong>(\d+) of (\d+) runs passed", para):
            n, m = map(int, re.search(r"(\d+) of (\d+) runs passed", para).groups())
            cls = "passed" if n == m else "failed"
        if cls is not None:
            body = body[:first] + f'<p class="verdict {cls}">' + body[first + 3:]
    return body


def render_html(markdown: str, folder: str | PathLike[str], title: str | None = None) -> str:
    """The page for ``markdown`` (a report.md), its images read from ``folder``; the run's scenario.yaml
    there, when it has one, goes at the end (folded): the page alone says what ran."""
    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    tokens = md.parse(markdown)
    _inline_images(tokens, Path(folder))
    body = _mark_verdicts(md.renderer.render(tokens, md.options, {}))
    scenario = Path(folder) / "scenario.yaml"
    if scenario.is_file():
        body += ("<h2>Scenario</h2>\n<details><summary>scenario.yaml, as run</summary>\n<pre><code>"
                 f"{html.escape(scenario.read_text(encoding='utf-8', errors='replace'))}</code></pre>\n</details>\n")
    if title is None:
        m = re.search(r"^# (.+)$", markdown, re.M)
        title = m.group(1) if m else "hil report"
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n<script>{_SCRIPT}</script>\n</head>\n"
            f"<body>\n<main>\n{body}</main>\n<footer>written by hil beside report.md (same content); "
            "self-contained: no network needed</footer>\n</body>\n</html>\n")


def write_html(report_md: str | PathLike[str]) -> Path:
    """Write report.html beside ``report_md`` from it; returns its path."""
    md_path = Path(report_md)
    page = render_html(md_path.read_text(encoding="utf-8"), md_path.parent)
    out = md_path.with_suffix(".html")
    out.write_text(page, encoding="utf-8")
    return out
