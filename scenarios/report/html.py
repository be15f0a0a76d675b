"""HTML pieces of the report and the index: one inline style sheet, escaped text, tables, embedded images.

Every page is one self-contained file: no script, no external style or font, images as ``data:`` URIs,
so that it reads the same offline, from a CI artifact or an e-mail attachment.
"""

from __future__ import annotations

import base64
from collections.abc import Iterable, Sequence
from html import escape

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 1.5em auto;
       max-width: 72em; padding: 0 1em; color: #1b1b1b; line-height: 1.4; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; } h2 { font-size: 1.2em; margin-top: 1.6em;
     border-bottom: 1px solid #ddd; } h3 { font-size: 1.05em; margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.92em; }
th, td { border: 1px solid #d4d4d4; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.badge { display: inline-block; padding: 0.05em 0.5em; border-radius: 0.3em; font-weight: 600;
         color: white; font-size: 0.9em; }
.pass { background: #2e7d32; } .fail { background: #c62828; } .error { background: #6a1b9a; }
.xfail { background: #8d6e63; } .xpass { background: #ef6c00; } .notrun { background: #757575; }
tr.failed td { background: #fdecea; } tr.errored td { background: #f3e5f5; }
.verdict { font-size: 1.1em; padding: 0.6em 0.8em; border-radius: 0.4em; margin: 0.6em 0; }
.verdict.pass { background: #e8f5e9; color: #1b5e20; } .verdict.fail { background: #fdecea; color: #b71c1c; }
.verdict.error { background: #f3e5f5; color: #4a148c; }
.unavailable { color: #6d4c41; background: #fff8e1; padding: 0.5em; border-left: 4px solid #ffb300; }
pre { background: #f7f7f7; padding: 0.6em; overflow: auto; font-size: 0.85em; max-height: 30em;
      white-space: pre-wrap; overflow-wrap: anywhere; }
img.figure { max-width: 100%; height: auto; border: 1px solid #eee; }
img.thumb { width: 100%; height: auto; border: 1px solid #ccc; } div.thumbs { width: 26em; }
.caption { color: #555; font-size: 0.9em; margin-top: 0.2em; } .muted { color: #777; }
dl.kv { display: grid; grid-template-columns: max-content auto; gap: 0.15em 1em; font-size: 0.92em; }
dl.kv dt { font-weight: 600; } dl.kv dd { margin: 0; }
"""


def text(value: object) -> str:
    """Escaped text."""
    return escape(str(value), quote=True)


def page(title: str, body: Iterable[str]) -> str:
    """A whole page: the head with the inline style sheet, then the body's pieces."""
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>{text(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
            + "\n".join(body) + "\n</body>\n</html>\n")


def badge(verdict: str) -> str:
    """A coloured PASS / FAIL / ERROR / XFAIL / XPASS label."""
    return f'<span class="badge {text(verdict)}">{text(verdict.upper())}</span>'


def table(headers: Sequence[str], rows: Iterable[Sequence[str]], row_classes: Sequence[str] = (),
          numeric: Sequence[int] = (), below: Sequence[str] = ()) -> str:
    """A table; cells are HTML already (escape text with ``text``); ``below[i]``, when given, is a row of
    the table's whole width under row i."""
    head = "".join(f"<th>{text(h)}</th>" for h in headers)
    out = [f"<table>\n<thead><tr>{head}</tr></thead>\n<tbody>"]
    for i, row in enumerate(rows):
        cls = row_classes[i] if i < len(row_classes) and row_classes[i] else ""
        cells = "".join(f'<td class="num">{c}</td>' if j in numeric else f"<td>{c}</td>"
                        for j, c in enumerate(row))
        out.append(f'<tr class="{cls}">{cells}</tr>' if cls else f"<tr>{cells}</tr>")
        if i < len(below) and below[i]:
            out.append(f'<tr class="{cls}"><td colspan="{len(headers)}">{below[i]}</td></tr>')
    out.append("</tbody>\n</table>")
    return "\n".join(out)


def png_uri(png: bytes) -> str:
    """A PNG as a ``data:`` URI."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def image(uri: str, alt: str, css: str = "figure") -> str:
    """An embedded image."""
    return f'<img class="{css}" src="{uri}" alt="{text(alt)}">'


def unavailable(reason: str) -> str:
    """The box that stands where a figure could not be made."""
    return f'<p class="unavailable">Figure not available: {text(reason)}</p>'


def key_values(pairs: Iterable[tuple[str, object]]) -> str:
    """A definition list of name: value (values escaped)."""
    items = "".join(f"<dt>{text(k)}</dt><dd>{text(v)}</dd>" for k, v in pairs)
    return f'<dl class="kv">{items}</dl>'


def preformatted(body: str, summary: str | None = None, open_: bool = False) -> str:
    """Preformatted text, folded under a summary line when one is given."""
    block = f"<pre>{text(body)}</pre>"
    if summary is None:
        return block
    return f"<details{' open' if open_ else ''}><summary>{text(summary)}</summary>{block}</details>"
