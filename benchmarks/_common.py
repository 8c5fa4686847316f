"""Helpers shared by the benchmark scripts: which jaxswim was measured, and writing a
benchmark's tables into the section of a markdown file between two markers."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path


def source_info(package_dir) -> dict:
    """Which jaxswim was measured: git commit, whether the package differs from it, and a
    hash of its sources (the package may be edited between commits)."""
    pkg = Path(package_dir).resolve()

    def git(*a):
        try:
            return subprocess.run(["git", *a], cwd=pkg, capture_output=True, text=True,
                                  check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return None

    digest = hashlib.sha256()
    for f in sorted(pkg.glob("*.py")):
        digest.update(f.name.encode() + f.read_bytes())
    status = git("status", "--porcelain", "--", str(pkg))
    return dict(git_commit=git("rev-parse", "HEAD"),
                package_modified=None if status is None else bool(status),
                package_sha256=digest.hexdigest()[:16])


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


def timed(fn, repeats: int):
    """``(median, times)``: the seconds of ``repeats`` calls of ``fn`` (blocked on its
    result) after one untimed call that compiles."""
    import statistics
    import time

    import jax

    jax.block_until_ready(fn())
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return statistics.median(times), times


def machine() -> dict:
    """The machine a benchmark ran on: platform, processor, CPUs, jax and its device."""
    import os
    import platform

    import jax

    return dict(platform=platform.platform(), processor=platform.processor(),
                cpus=os.cpu_count(), jax=jax.__version__, device=str(jax.devices()[0]))
