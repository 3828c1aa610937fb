"""The README stays a page for users, and the repository cites nothing outside itself.

The README's length is held here (history goes to docs/results.md); every tracked file is read for
citations of files that only exist outside the repository (what the code takes from the paper and
the authors' code is stated in docs/paper_notes.md).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Lines the README may have: room for its sections (what it is, the two commands, a picture, nodes and
#: interfaces, /plan, replay, one benchmark table, scenes, set-ups, tests), not for a results diary.
README_MAX_LINES = 250

#: Citations of files outside the repository: the project's private reference notes and its shared folder.
OUTSIDE_CITATIONS = re.compile(r"REFERENCE\.md|/work/shared|\.\./shared")


def tracked_files() -> list[Path]:
    """Every file git tracks in this checkout (skipped where git or the .git folder is missing)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"no git checkout to list tracked files: {exc}")
    return [ROOT / name for name in out.decode().split("\0") if name]


def test_readme_is_at_most_250_lines():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, (
        f"README.md has {len(lines)} lines (at most {README_MAX_LINES}): move results and history to docs/results.md")


def test_readme_links_and_picture_exist():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"(?:\]\(|src=\")((?:docs|ca3p_\w+|bringup)/[^)\"#\s]+)", text)
    assert "docs/img/plan_paper_scene1.png" in targets
    for target in targets:
        assert (ROOT / target).is_file(), f"README.md links to {target}, which is not in the repository"


def test_no_tracked_file_cites_files_outside_the_repository():
    me = Path(__file__).resolve()
    offenders = []
    for path in tracked_files():
        if path.resolve() == me or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # binary (images, recordings)
        for number, line in enumerate(text.splitlines(), 1):
            if OUTSIDE_CITATIONS.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:100]}")
    assert not offenders, "cite docs/paper_notes.md instead:\n" + "\n".join(offenders)


def github_anchor(title: str) -> str:
    """The anchor GitHub gives a Markdown heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def test_cited_sections_of_the_docs_exist():
    """Every ``docs/<page>.md#anchor`` cited in a tracked file names a heading of that page."""
    cited = []
    for path in tracked_files():
        if path.suffix not in (".py", ".md", ".yaml") or not path.is_file():
            continue
        text = path.read_text(encoding="utf-8")
        cited += [(path, page, anchor) for page, anchor in re.findall(r"(paper_notes|results)\.md#([\w-]+)", text)]
    assert any(page == "paper_notes" for _, page, _ in cited), "nothing cites a section of docs/paper_notes.md"
    for path, page, anchor in cited:
        headings = re.findall(r"^#+ (.+)$", (ROOT / "docs" / f"{page}.md").read_text(encoding="utf-8"), re.M)
        assert anchor in {github_anchor(h) for h in headings}, (
            f"{path.relative_to(ROOT)} cites docs/{page}.md#{anchor}, a section that page lacks")
