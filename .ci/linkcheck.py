#!/usr/bin/env python3
"""Check the relative links of the repository's Markdown documentation.

Usage: python3 .ci/linkcheck.py [FILE.md ...]
Without arguments: README.md, CHANGELOG.md and every docs/**/*.md.

Every link [text](target), image ![alt](target), reference definition
[label]: target and HTML href="…"/src="…" outside code is checked:
  - a relative path must exist, and must stay inside the repository;
  - a #anchor must name a heading of the target file (GitHub's slugs: lower
    case, punctuation dropped, spaces to hyphens, -1, -2, … for repeats) or
    an explicit <a id="…"> / <a name="…">.
Links with a scheme (https:, mailto:, …) are not fetched.
Exits 1 after naming every broken link as FILE:LINE: LINK: why.
Python standard library only.
"""

import re
import sys
from pathlib import Path
from urllib.parse import unquote

ROOT = Path(__file__).resolve().parent.parent

FENCE = re.compile(r"^\s{0,3}(```+|~~~+)")
INLINE_CODE = re.compile(r"(`+)(.+?)\1")
# [text](target "title") and ![alt](target); text may hold one level of brackets.
INLINE_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+[\"'(].*?[\"')])?\s*\)")
REF_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
HTML_ATTR = re.compile(r"""\b(?:href|src)\s*=\s*["']([^"']+)["']""")
HTML_ANCHOR = re.compile(r"""<a\s+[^>]*\b(?:id|name)\s*=\s*["']([^"']+)["']""")
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def slug(text):
    """GitHub's anchor for a heading's text."""
    text = INLINE_CODE.sub(lambda m: m.group(2), text)
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)  # links: keep the text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML
    text = text.replace("*", "").replace("~", "")
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def lines_outside_code(path):
    """(line number, text) of every line not in a fenced code block, inline code removed."""
    fence = None
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        m = FENCE.match(line)
        if fence:
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence):
                fence = None
            continue
        if m:
            fence = m.group(1)
            continue
        yield n, INLINE_CODE.sub("", line)


_anchors = {}


def anchors(path):
    """Every anchor a Markdown file defines."""
    if path not in _anchors:
        found, seen = set(), {}
        fence = None
        for line in path.read_text(encoding="utf-8").splitlines():
            m = FENCE.match(line)
            if fence:
                if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence):
                    fence = None
                continue
            if m:
                fence = m.group(1)
                continue
            h = HEADING.match(line)
            if h:
                s = slug(h.group(2))
                k = seen.get(s, 0)
                seen[s] = k + 1
                found.add(s if k == 0 else f"{s}-{k}")
            found.update(HTML_ANCHOR.findall(line))
        _anchors[path] = found
    return _anchors[path]


def targets(line):
    for rx in (INLINE_LINK, HTML_ATTR):
        for m in rx.finditer(line):
            yield m.group(1)
    m = REF_DEF.match(line)
    if m:
        yield m.group(1)


def check(md):
    errors = []
    for n, line in lines_outside_code(md):
        for link in targets(line):
            if not link or SCHEME.match(link) or link.startswith("//"):
                continue
            path_part, _, anchor = link.partition("#")
            if path_part:
                target = (md.parent / unquote(path_part)).resolve()
                try:
                    target.relative_to(ROOT)
                except ValueError:
                    errors.append((md, n, link, "points outside the repository"))
                    continue
                if not target.exists():
                    errors.append((md, n, link, "no such file or folder"))
                    continue
            else:
                target = md
            if anchor:
                if target.is_dir() or target.suffix.lower() not in (".md", ".markdown"):
                    errors.append((md, n, link, "an anchor into a file that is not Markdown"))
                elif unquote(anchor) not in anchors(target):
                    errors.append((md, n, link, f"no heading or anchor '{anchor}' in {target.relative_to(ROOT)}"))
    return errors


def main(argv):
    if argv:
        files = [Path(a).resolve() for a in argv]
    else:
        files = [ROOT / "README.md", ROOT / "CHANGELOG.md"]
        files += sorted((ROOT / "docs").rglob("*.md"))
        files = [f for f in files if f.exists()]
    errors = []
    for f in files:
        errors += check(f)
    for md, n, link, why in errors:
        print(f"{md.relative_to(ROOT)}:{n}: {link}: {why}", file=sys.stderr)
    print(f"linkcheck: {len(files)} files, {len(errors)} broken links")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
