"""Writing a benchmark's tables into the section of a markdown file between two markers."""

from __future__ import annotations

from pathlib import Path


def replace_section(path: Path, begin: str, end: str, body: str,
                    default: str = "# Benchmarks\n") -> None:
    """Put ``body`` between the ``begin`` and ``end`` markers of ``path`` (appended, markers
    included, when they are missing; ``default`` is the text of a missing file)."""
    text = path.read_text() if path.exists() else default
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = f"{head}{begin}\n{body}\n{end}{rest.split(end, 1)[1]}"
    else:
        text += f"\n{begin}\n{body}\n{end}\n"
    path.write_text(text)
    print(f"updated {path}")
