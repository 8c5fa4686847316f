"""Every code block of the README and of the documentation's guides runs, so the docs cannot
drift from the code.

A page's fenced blocks run in order, in one namespace, in a fresh working folder:

* ``python`` blocks are executed;
* ``bash`` blocks hold command lines (a trailing backslash continues a line, ``#`` starts a
  comment): each ``jaxswim ...`` line runs through the CLI's ``main`` in-process and must
  exit 0; ``pip install ...`` lines are the set-up that CI itself performs and are skipped;
  any other command fails the test (a guide shows only what this runner can check);
* ``text`` blocks (output, file formats, diagrams) are not run.

A page whose first line is ``<!-- docs-test: slow ... -->`` runs in the slow tier; one whose
first line starts ``<!-- docs-test: slow, fully optimised`` also compiles fully optimised
(``@pytest.mark.full_optimisation``, tests/conftest.py: its examples spend their time running).
"""

from __future__ import annotations

import pathlib
import re
import shlex

import pytest

from jaxswim._cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "docs" / "index.md", ROOT / "docs" / "getting-started.md",
         *sorted((ROOT / "docs" / "guides").glob("*.md"))]
FENCE = re.compile(r"^( *)```([A-Za-z]*)\s*$")
RUNNABLE = {"python", "bash"}


def blocks(text: str):
    """The fenced blocks of a Markdown page as ``(language, code, line)``; every opening
    fence must name its language (``python``, ``bash`` or ``text``)."""
    out, lines, i = [], text.split("\n"), 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if m:
            indent, lang, start = len(m.group(1)), m.group(2), i + 1
            if lang not in RUNNABLE | {"text"}:
                raise AssertionError(f"line {start}: a code block must be python, bash or text, "
                                     f"got {lang!r}")
            i += 1
            body = []
            while i < len(lines) and not FENCE.match(lines[i]):
                body.append(lines[i][indent:])
                i += 1
            out.append((lang, "\n".join(body), start))
        i += 1
    return out


def commands(code: str):
    """The command lines of a bash block, continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n", " ", code)
    for line in joined.split("\n"):
        argv = shlex.split(line, comments=True)
        if argv:
            yield argv


def _is_slow(page: pathlib.Path) -> bool:
    return page.read_text().startswith("<!-- docs-test: slow")


def _param(page):
    name = str(page.relative_to(ROOT))
    marks = [pytest.mark.slow] if _is_slow(page) else []
    if page.read_text().startswith("<!-- docs-test: slow, fully optimised"):
        marks.append(pytest.mark.full_optimisation)
    return pytest.param(page, id=name, marks=marks)


def test_the_docs_home_page_is_the_readme():
    """``docs/index.md`` is the README with its links made relative to ``docs/``, so the
    two cannot drift apart (regenerate it with the same two replacements)."""
    readme = (ROOT / "README.md").read_text()
    expected = readme.replace("](docs/", "](").replace("(experiments/filament_stroke.png)",
                                                       "(figures/filament_stroke.png)")
    assert (ROOT / "docs" / "index.md").read_text() == expected


def test_every_block_names_its_language():
    for page in PAGES + sorted((ROOT / "docs").rglob("*.md")):
        blocks(page.read_text())  # raises on an unlabeled or unknown block


@pytest.mark.parametrize("page", [_param(p) for p in PAGES])
def test_code_blocks_run(page, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__docs__"}
    ran = 0
    for lang, code, line in blocks(page.read_text()):
        where = f"{page.name}, block at line {line}"
        if lang == "python":
            exec(compile(code, where, "exec"), namespace)
            ran += 1
        elif lang == "bash":
            for argv in commands(code):
                if argv[:2] == ["pip", "install"]:
                    continue
                assert argv[0] == "jaxswim", f"{where}: cannot run {' '.join(argv)!r}"
                try:
                    code_ = main(argv[1:])
                except SystemExit as e:  # argparse's --help/--list exits
                    code_ = e.code
                err = capsys.readouterr().err
                assert code_ in (0, None), f"{where}: {' '.join(argv)} exited {code_}: {err}"
                ran += 1
    assert ran > 0 or page.name == "index.md" or not blocks(page.read_text())
