"""The repository stands alone: no tracked file cites documents that live outside it.

docs/model.md holds the conventions, numbers and equations the code relies on. Code and docs
cite it as "docs/model.md (8)" (an equation) or "docs/model.md §5" (a section); every such
citation must name a tag or a heading that docs/model.md defines.
"""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "docs" / "model.md"

BEING_REWRITTEN: frozenset[str] = frozenset()
"""Files left out while being rewritten (none now)."""
"""Files the outside-document check skips (the citation check still covers them)."""

# The two document names, upper case and whole words (so MjSpec, build_spec and STATE_SPEC
# pass). Built from pieces so that this file does not match itself.
OUTSIDE_DOCUMENT = re.compile(
    r"\b(?:" + "SP" + "EC" + "|" + "CONVEN" + "TIONS" + "|" + "NO" + "TES" + r"\.md" + r")\b"
)

# "model.md (8)", "model.md (M3)", "model.md (8)-(9)", "model.md (27) and (28)"; a citation
# wrapped inside a Python comment may carry "#" between its parts.
EQUATION_CITATION = re.compile(r"model\.md((?:[\s#]*(?:,|-|and|or|to)?[\s#]*\(M?\d+\))+)")
SECTION_CITATION = re.compile(r"model\.md,?[\s#]*§\s*(\d+(?:\.\d+)?)")
TAG = re.compile(r"\((M?\d+)\)")
HEADING = re.compile(r"^#{2,4} (\d+(?:\.\d+)?)\.? ", re.MULTILINE)


def tracked_files() -> list[str]:
    """Returns the tracked .py and .md files, relative to the repository root."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "--", "*.py", "*.md"],
            cwd=ROOT,
            capture_output=True,
            check=True,
            text=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [p for p in out.split("\0") if p and (ROOT / p).is_file()]


def defined_equations() -> list[str]:
    """Returns the tags that end a line inside a fenced code block of docs/model.md."""
    tags, in_code = [], False
    for line in MODEL.read_text(encoding="utf-8").splitlines():
        if line.strip().startswith("```"):
            in_code = not in_code
        elif in_code and (match := re.search(r"\((M?\d+)\)\s*$", line)):
            tags.append(match.group(1))
    return tags


def test_no_file_cites_an_outside_document():
    hits = []
    for path in tracked_files():
        if path in BEING_REWRITTEN:
            continue
        for number, line in enumerate((ROOT / path).read_text(encoding="utf-8").splitlines(), 1):
            if OUTSIDE_DOCUMENT.search(line):
                hits.append(f"{path}:{number}: {line.strip()}")
    assert not hits, "cite docs/model.md instead:\n" + "\n".join(hits)


def test_model_defines_each_equation_once():
    tags = defined_equations()
    assert len(tags) >= 30
    assert sorted({t for t in tags if tags.count(t) > 1}) == []
    own = sorted(int(t[1:]) for t in tags if t.startswith("M"))
    assert own == list(range(1, len(own) + 1)), "number the (M) tags 1, 2, 3, ..."


def test_model_cites_only_its_own_tags():
    text = MODEL.read_text(encoding="utf-8")
    cited = set(re.findall(r"\((M\d+)\)", text))
    assert cited <= set(defined_equations())


def test_every_citation_of_the_model_exists():
    equations = set(defined_equations())
    sections = set(HEADING.findall(MODEL.read_text(encoding="utf-8")))
    bad = []
    for path in tracked_files():
        text = (ROOT / path).read_text(encoding="utf-8")
        for match in EQUATION_CITATION.finditer(text):
            bad += [f"{path}: ({t})" for t in TAG.findall(match.group(1)) if t not in equations]
        bad += [f"{path}: §{s}" for s in SECTION_CITATION.findall(text) if s not in sections]
    assert not bad, "docs/model.md does not define:\n" + "\n".join(bad)


def test_the_patterns_catch_what_they_must():
    assert OUTSIDE_DOCUMENT.search("see " + "SP" + "EC" + " 5")
    assert OUTSIDE_DOCUMENT.search("(" + "CONVEN" + "TIONS" + " tier d)")
    for fine in ("MjSpec", "build_spec", "STATE_" + "SP" + "EC", "batch spec", "spec bounds"):
        assert not OUTSIDE_DOCUMENT.search(fine)
    found = EQUATION_CITATION.search("docs/model.md (8)-(9) and")
    assert found and TAG.findall(found.group(1)) == ["8", "9"]
    assert SECTION_CITATION.findall("docs/model.md §5.3, then") == ["5.3"]
