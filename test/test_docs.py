"""The documentation is for the package's users: every link resolves inside the repository, and
neither the docs nor the package's comments read like a work diary.

Checked files: README.md and docs/*.md (links and words), and the comments and docstrings of
every module under fts_control/ (words).

Links. A markdown link `[text](target)` must name a file or directory of the repository,
relative to the file that holds it; a bare `file.md#anchor` reference in the text (not a link,
so read as a path) may also be relative to the repository's root. An `#anchor` must be
the GitHub anchor of one of that file's headings (lowercase, punctuation but `-` and `_`
dropped, spaces to `-`, `-1`, `-2`, ... for repeats; headings inside code fences do not count).
A target that leaves the repository's root (`../` too many times), an absolute path (`/work`,
`/tmp`, any leading `/`), a `file:` URL or a mention of `../shared` anywhere fails. A web link
fails unless its host is public upstream documentation (`EXTERNAL_HOSTS`).

Diary words, matched case-insensitively in prose, i.e. outside code fences and `code spans`:
- "session" / "sessions" as a word (not inside an identifier such as `start_new_session`,
  where `_` joins it to its neighbours). ROS 2 has no sessions: a doc that means a run, a
  domain or a process says so. The only allowed uses are the technical compounds of
  `ALLOWED_SESSION_PHRASES` (an SSH or login session, pytest's session scope).
- "issue N", "issue #N", "issues N" and "item N": tracker numbers. A doc refers to a numbered
  section of another doc by a link to its heading (`paper-gaps.md#15-discretisation`), not by
  "item 15". The paper's own numbering ("eq 41", "Section 5") is not matched.
- "load average": the load of other work during a measurement; a figure's conditions are said
  in words ("2-core machine shared with other work, default scheduler").
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path
from urllib.parse import urlparse

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MODULES = sorted((ROOT / "fts_control").rglob("*.py"))

#: Hosts of public upstream documentation a doc may link to.
EXTERNAL_HOSTS = {"ros.org", "docs.ros.org", "github.com", "design.ros2.org"}

#: Uses of "session" that name a technical thing, not a work diary.
ALLOWED_SESSION_PHRASES = ("ssh session", "login session", "terminal session", "pytest session")

DIARY_PATTERNS = {
    "session": re.compile(r"\bsessions?\b", re.IGNORECASE),
    "issue number": re.compile(r"\bissues?\s+#?\d+", re.IGNORECASE),
    "item number": re.compile(r"\bitems?\s+\d+", re.IGNORECASE),
    "load average": re.compile(r"\bload\s+averages?\b", re.IGNORECASE),
}

FENCE = re.compile(r"^\s*(```|~~~)")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
MARKDOWN_LINK = re.compile(r"\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
BARE_ANCHOR_REFERENCE = re.compile(r"(?<![\w/.(-])((?:[\w.-]+/)*[\w.-]+\.md#[\w-]+)")


def prose_lines(path: Path) -> list[tuple[int, str]]:
    """The lines of a markdown file outside code fences: (line number, text)."""
    lines, in_fence = [], False
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if FENCE.match(line):
            in_fence = not in_fence
        elif not in_fence:
            lines.append((number, line))
    return lines


def without_code_spans(text: str) -> str:
    return CODE_SPAN.sub(" ", text)


def heading_anchors(path: Path) -> set[str]:
    """GitHub's anchors of a markdown file's headings."""
    anchors: set[str] = set()
    for _, line in prose_lines(path):
        heading = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not heading:
            continue
        text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.group(1))  # a link's text stays
        slug = re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")
        anchor, repeat = slug, 0
        while anchor in anchors:
            repeat += 1
            anchor = f"{slug}-{repeat}"
        anchors.add(anchor)
    return anchors


def link_targets(path: Path) -> list[tuple[int, str]]:
    """The targets of a markdown file's links `[text](target)`: (line number, target)."""
    return [(number, match.group(1))
            for number, line in prose_lines(path) for match in MARKDOWN_LINK.finditer(line)]


def bare_references(path: Path) -> list[tuple[int, str]]:
    """The `file.md#anchor` references of a markdown file's text outside its links."""
    return [(number, match.group(1))
            for number, line in prose_lines(path)
            for match in BARE_ANCHOR_REFERENCE.finditer(MARKDOWN_LINK.sub(" ", line))]


def link_problem(source: Path, target: str) -> str | None:
    """Why `target`, a link in `source`, does not resolve inside the repository (None: it does)."""
    url = urlparse(target)
    if url.scheme in ("http", "https"):
        host = url.hostname or ""
        if any(host == allowed or host.endswith("." + allowed) for allowed in EXTERNAL_HOSTS):
            return None
        return f"external link to {host} (allowed hosts: {sorted(EXTERNAL_HOSTS)})"
    if url.scheme:
        return f"{url.scheme}: link"
    file_part, _, anchor = target.partition("#")
    if file_part.startswith("/"):
        return "absolute path"
    resolved = (source.parent / file_part).resolve() if file_part else source
    if not resolved.is_relative_to(ROOT):
        return "leaves the repository"
    if not resolved.exists():
        return "no such file"
    if anchor and resolved.suffix == ".md" and anchor not in heading_anchors(resolved):
        return f"no heading with anchor #{anchor} in {resolved.relative_to(ROOT)}"
    return None


def diary_words(text: str) -> list[str]:
    """The diary words of `text` (prose without its code spans), each as matched."""
    prose = without_code_spans(text)
    allowed = prose.lower()
    for phrase in ALLOWED_SESSION_PHRASES:
        allowed = allowed.replace(phrase, " " * len(phrase))
    found = []
    for name, pattern in DIARY_PATTERNS.items():
        searched = allowed if name == "session" else prose
        found += [f"{name}: {match.group(0)!r}" for match in pattern.finditer(searched)]
    return found


def comments_and_docstrings(path: Path) -> list[tuple[int, str]]:
    """A module's comments and docstrings: (line number, text)."""
    source = path.read_text(encoding="utf-8")
    texts = [(token.start[0], token.string)
             for token in tokenize.generate_tokens(io.StringIO(source).readline)
             if token.type == tokenize.COMMENT]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            docstring = ast.get_docstring(node, clean=False)
            if docstring is not None:
                first = node.body[0].lineno
                texts += [(first + offset, line) for offset, line in enumerate(docstring.splitlines())]
    return texts


def relative(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("doc", DOCS, ids=relative)
def test_every_link_resolves_inside_the_repository(doc):
    broken = [f"{relative(doc)}:{number}: {target}: {problem}"
              for number, target in link_targets(doc)
              if (problem := link_problem(doc, target))]
    broken += [f"{relative(doc)}:{number}: {target}: {problem}"
               for number, target in bare_references(doc)
               if (problem := link_problem(doc, target)) and link_problem(ROOT / "README.md", target)]
    broken += [f"{relative(doc)}:{number}: mentions ../shared, outside the repository"
               for number, line in prose_lines(doc) if "../shared" in line]
    assert broken == []


@pytest.mark.parametrize("doc", DOCS, ids=relative)
def test_docs_hold_no_diary(doc):
    found = [f"{relative(doc)}:{number}: {word}"
             for number, line in prose_lines(doc) for word in diary_words(line)]
    assert found == []


def test_package_comments_and_docstrings_hold_no_diary():
    found = [f"{relative(module)}:{number}: {word}"
             for module in MODULES
             for number, text in comments_and_docstrings(module) for word in diary_words(text)]
    assert found == []


# The checks themselves, on text made to pass and to fail.

def test_diary_words_are_found_and_legitimate_text_is_not():
    assert diary_words("measured this session, as in session 2") == [
        "session: 'session'", "session: 'session'"]
    assert diary_words("see issue 15, Issue #3 and item 4") == [
        "issue number: 'issue 15'", "issue number: 'Issue #3'", "item number: 'item 4'"]
    assert diary_words("at a load average of 3") == ["load average: 'load average'"]
    assert diary_words("Popen(start_new_session=True); `scope=\"session\"`; over an SSH session") == []
    assert diary_words("eq 41, Section 5, issued 3 goals, the items of 4 lists, 15 items") == []


def test_broken_links_are_found():
    doc = ROOT / "docs" / "topics.md"
    assert link_problem(doc, "study.md#at-a-drivers-sampling") is None
    assert link_problem(doc, "../README.md#what-is-where") is None
    assert link_problem(doc, "../fts_control/cli.py") is None
    assert link_problem(doc, "study.md#no-such-heading").startswith("no heading")
    assert link_problem(doc, "no_such_file.md") == "no such file"
    assert link_problem(doc, "../../shared/STYLE.md") == "leaves the repository"
    assert link_problem(doc, "/work/main/README.md") == "absolute path"
    assert link_problem(doc, "file:///tmp/x.md") == "file: link"
    assert link_problem(doc, "https://docs.ros.org/en/jazzy/") is None
    assert link_problem(doc, "https://example.com/x").startswith("external link")


def test_headings_anchor_as_on_github(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("# Spinning, and what 1 kHz costs here\n## `fts-control recover A.mcap`\n"
                   "### 15. Discretisation\n## Repeat\n## Repeat\n```\n# not a heading\n```\n",
                   encoding="utf-8")
    assert heading_anchors(doc) == {"spinning-and-what-1-khz-costs-here", "fts-control-recover-amcap",
                                    "15-discretisation", "repeat", "repeat-1"}
    doc.write_text("[a](x.md) and see docs/y.md#top, `code` [b](z.md#h \"title\")\n", encoding="utf-8")
    assert link_targets(doc) == [(1, "x.md"), (1, "z.md#h")]
    assert bare_references(doc) == [(1, "docs/y.md#top")]
