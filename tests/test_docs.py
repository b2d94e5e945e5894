"""The user guide (``docs/user-guide.md``) stays true: its examples run, its commands match.

Every fenced ```` ```python ```` block is executed in order in one shared namespace (the
blocks build on each other, as a reader pasting them into one session would), compiled with
the guide's own file name and line numbers so a failure points at the line of the guide.
The Quick start must carry the README's two commands verbatim (the README is what CI runs),
and no heading may be an empty placeholder.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "user-guide.md"
README = ROOT / "README.md"

_FENCE = re.compile(r"^```\s*([\w+-]*)\s*$")
_HEADING = re.compile(r"^(#{1,6})\s+\S")


class Block(NamedTuple):
    """A fenced code block: its language tag, first content line (1-based) and text."""

    lang: str
    line: int
    source: str


def fenced_blocks(text: str) -> list[Block]:
    """Fenced blocks of a Markdown text (fences at the start of a line, no nesting)."""
    blocks: list[Block] = []
    lang: str | None = None
    start = 0
    body: list[str] = []
    for i, line in enumerate(text.splitlines(), start=1):
        m = _FENCE.match(line)
        if lang is None:
            if m:
                lang, start, body = m.group(1), i + 1, []
        elif m and not m.group(1):
            blocks.append(Block(lang, start, "\n".join(body) + "\n"))
            lang = None
        else:
            body.append(line)
    if lang is not None:
        raise ValueError(f"unclosed code fence opened before line {start}")
    return blocks


def _readme_command(marker: str) -> str:
    text = README.read_text(encoding="utf-8")
    after = text.split(f"<!-- {marker} -->", 1)
    assert len(after) == 2, f"README.md has no <!-- {marker} --> marker"
    return fenced_blocks(after[1])[0].source.strip()


def test_fenced_block_parser() -> None:
    """The extractor keeps language, line numbers and content of each block."""
    text = "intro\n```python\nx = 1\n\ny = 2\n```\ntext\n```\nplain\n```\n"
    assert fenced_blocks(text) == [
        Block("python", 3, "x = 1\n\ny = 2\n"),
        Block("", 9, "plain\n"),
    ]
    with pytest.raises(ValueError, match="unclosed code fence"):
        fenced_blocks("```python\nx = 1\n")


def test_user_guide_python_examples_run() -> None:
    """Every ```python block of the user guide runs, in order, in one namespace."""
    blocks = [b for b in fenced_blocks(GUIDE.read_text(encoding="utf-8")) if b.lang == "python"]
    assert len(blocks) >= 10, "the user guide should carry its API examples"
    namespace: dict[str, object] = {"__name__": "user_guide"}
    for block in blocks:
        # Pad with blank lines so tracebacks give the guide's own line numbers.
        code = compile("\n" * (block.line - 1) + block.source, str(GUIDE), "exec")
        try:
            exec(code, namespace)
        except Exception as exc:  # report which example broke, with the guide's line
            pytest.fail(
                f"docs/user-guide.md example starting at line {block.line} raised "
                f"{type(exc).__name__}: {exc}"
            )


@pytest.mark.parametrize("marker", ["main-command", "test-command"])
def test_quick_start_carries_the_readme_commands(marker: str) -> None:
    """The Quick start has the README's commands verbatim (CI runs the README's)."""
    command = _readme_command(marker)
    bash = [b.source.strip() for b in fenced_blocks(GUIDE.read_text(encoding="utf-8"))
            if b.lang == "bash"]
    assert command in bash, f"docs/user-guide.md lacks the README's {marker}: {command}"


def test_no_placeholder_headings() -> None:
    """Every heading is followed by some content before the next heading."""
    lines = GUIDE.read_text(encoding="utf-8").splitlines()
    in_code = False
    headings: list[tuple[int, str]] = []
    content_after: dict[int, bool] = {}
    for i, line in enumerate(lines, start=1):
        if _FENCE.match(line):
            in_code = not in_code
            if headings:
                content_after[headings[-1][0]] = True
            continue
        if not in_code and _HEADING.match(line):
            headings.append((i, line))
            content_after[i] = False
        elif line.strip() and headings:
            content_after[headings[-1][0]] = True
    empty = [f"line {i}: {text}" for i, text in headings if not content_after[i]]
    assert headings and not empty, f"headings without content: {empty}"
    for required in ("Install", "Quick start", "Conventions", "Dynamics API tour"):
        assert any(text.lstrip("#").strip() == required for _, text in headings), required
