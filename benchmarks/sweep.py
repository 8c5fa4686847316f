"""End-to-end sweep benchmark: `jaxswim sweep` of a 32x32x32 grid, process start, compile
and writing included, on 1 and on 4 emulated CPU devices, and peak memory against chunk size.

Each configuration runs as a fresh process (`python -m jaxswim sweep ... --json`) under a small
wrapper that reports the process's peak resident memory (``ru_maxrss``). Results go to
``benchmarks/results/sweep.json`` and into ``benchmarks/README.md`` between markers.

    python benchmarks/sweep.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BEGIN, END = "<!-- sweep:begin -->", "<!-- sweep:end -->"

WRAPPER = """
import resource, sys
from jaxswim._cli import main
rc = main(sys.argv[1:])
print("MAXRSS_KB", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)
raise SystemExit(rc)
"""


def run(n_side: int, chunk: int, devices: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "grid.csv")
        argv = ["sweep", "--case", "i", "--epsilon", "0.4", "--omega", f"0.05:2:{n_side}:log",
                "--alpha", f"1:30:{n_side}:log", "--delta", f"0.5:5:{n_side}",
                "--out", out, "--chunk", str(chunk), "--json"]
        env = dict(os.environ)
        if devices > 1:
            env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", WRAPPER, *argv], env=env,
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(p.stderr)
        summary = json.loads(p.stdout.strip().splitlines()[-1])
        rss = [int(line.split()[1]) for line in p.stderr.splitlines()
               if line.startswith("MAXRSS_KB")][0]
        size = os.path.getsize(out)
    designs = n_side**3
    return dict(designs=designs, chunk=chunk, devices=devices, wall_s=wall,
                designs_per_s_end_to_end=designs / wall, sweep_seconds=summary["seconds"],
                designs_per_s_in_sweep=summary["designs_per_s"],
                converged=summary["converged"], peak_rss_mb=rss / 1024, csv_bytes=size)


def markdown(rows, mem_rows) -> str:
    lines = ["| grid | chunk | devices | wall s (end to end) | designs/s end to end | "
             "designs/s inside the sweep | converged | peak RSS MB |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows + mem_rows:
        side = round(r["designs"] ** (1 / 3))
        lines.append(f"| {side}^3 | {r['chunk']} | {r['devices']} | {r['wall_s']:.1f} | "
                     f"{r['designs_per_s_end_to_end']:,.0f} | {r['designs_per_s_in_sweep']:,.0f} "
                     f"| {r['converged']} | {r['peak_rss_mb']:.0f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="8^3 grid, fewer chunk sizes")
    args = ap.parse_args(argv)
    side = 8 if args.quick else 32
    rows = [run(side, 4096, 1), run(side, 4096, 4)]
    chunks = (256, 4096) if args.quick else (256, 1024, 4096, 16384)
    mem_rows = [run(side, c, 1) for c in chunks if c != 4096]
    res = dict(machine=dict(cpu_count=os.cpu_count(), platform=platform.platform(),
                            loadavg=os.getloadavg()), devices=rows, chunk_sizes=mem_rows)
    table = markdown(rows, mem_rows)
    print(table)
    if args.quick:
        return
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "sweep.json").write_text(json.dumps(res, indent=2))
    readme = HERE / "README.md"
    text = readme.read_text() if readme.exists() else "# Benchmarks\n"
    block = (f"{BEGIN}\n{table}\n\nMachine: {res['machine']['cpu_count']} CPU cores, load "
             f"average at start {tuple(round(x, 2) for x in res['machine']['loadavg'])}. "
             "Each row is one fresh process; 4 devices are emulated with "
             "`XLA_FLAGS=--xla_force_host_platform_device_count=4` on the same cores.\n{END}")
    block = block.replace("{END}", END)
    if BEGIN in text:
        text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text += ("\n## `sweep.py`\n\n`jaxswim sweep` of a 32x32x32 grid end to end (process "
                 "start, compile and CSV writing included) on 1 and 4 emulated devices, and "
                 "peak resident memory against `--chunk`.\n\n" + block + "\n")
    readme.write_text(text)


if __name__ == "__main__":
    main()
