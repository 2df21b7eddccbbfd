"""The report's HTML: its Markdown rendered, with the figures embedded (SVG)."""

from __future__ import annotations

import html
import re
from typing import Iterator, Mapping


def _inline(text: str, images: Mapping[str, str]) -> str:
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\*([^*]+)\*", r"<em>\1</em>", out)
    out = re.sub(r"\[([^\]]+)\]\((#[^)]+)\)", r'<a href="\2">\1</a>', out)
    return out


def to_html(md: str, images: Mapping[str, str]) -> str:
    """A self-contained HTML page from the report's Markdown subset (headings, paragraphs,
    lists, pipe tables, images, anchors, inline code and emphasis).

    Parameters
    ----------
    md : str
        The report's Markdown.
    images : mapping of str to str
        Image path (the Markdown's SVG file) -> a data URI of it, embedded in the page.

    Returns
    -------
    str
        The HTML page.
    """
    return "".join(html_parts(md, images))


#: The page's style sheet.
STYLE = ("body{font-family:sans-serif;max-width:70em;margin:2em auto;line-height:1.4}"
         "table{border-collapse:collapse;font-size:90%;margin:1em 0}"
         "td,th{border:1px solid #bbb;padding:.25em .5em}th{background:#eee}"
         # a long path or reason breaks inside its cell rather than widening the table
         "td{overflow-wrap:anywhere}"
         "img{max-width:100%}code{background:#f4f4f4}")


def html_parts(md: str, images: Mapping[str, str]) -> Iterator[str]:
    """The page of :func:`to_html` in consecutive parts, each image's data URI looked up in
    `images` as its line is reached: written part by part, a report of many figures is never
    held whole.

    Parameters
    ----------
    md : str
        The report's Markdown.
    images : mapping of str to str
        Image path -> data URI (a mapping that encodes on lookup keeps one image at a time).

    Yields
    ------
    str
        Consecutive parts of the page.
    """
    yield ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           "<title>Data reduction report</title><style>" + STYLE + "</style></head><body>\n")
    for k, part in enumerate(_body(md, images)):
        if k:
            yield "\n"
        yield part
    yield "\n</body></html>\n"


def _body(md: str, images: Mapping[str, str]) -> Iterator[str]:
    """The page's body elements, in order."""
    lines, i = md.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("<a id="):
            yield line
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            yield f"<h{level}>{_inline(line[level:].strip(), images)}</h{level}>"
        elif line.startswith("!["):
            mm = re.match(r"!\[(.*)\]\((.*)\)", line)
            yield (f'<figure><img src="{images[mm.group(2)]}" '
                   f'alt="{html.escape(mm.group(1))}"></figure>')
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                cells = re.split(r"(?<!\\)\|", lines[i].strip().strip("|"))
                rows.append([c.strip().replace("\\|", "|") for c in cells])
                i += 1
            head, rest = rows[0], [r for r in rows[1:] if not set("".join(r)) <= set("-: ")]
            yield ("<table><thead><tr>" + "".join(f"<th>{_inline(c, images)}</th>"
                                                  for c in head) + "</tr></thead><tbody>")
            for r in rest:
                yield "<tr>" + "".join(f"<td>{_inline(c, images)}</td>" for c in r) + "</tr>"
            yield "</tbody></table>"
            continue
        elif line.lstrip().startswith("- "):
            items = []
            while i < len(lines) and lines[i].lstrip().startswith("- "):
                items.append(f"<li>{_inline(lines[i].lstrip()[2:], images)}</li>")
                i += 1
            yield "<ul>" + "".join(items) + "</ul>"
            continue
        elif line.strip():
            yield f"<p>{_inline(line, images)}</p>"
        i += 1
