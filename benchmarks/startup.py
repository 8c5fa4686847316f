"""Start-up time a CLI user feels: first and repeated calls, with and without the persistent
compilation cache.

Every measurement is a fresh process (``python -m jaxswim ...``), wall time from start to
exit, on this machine, in one run:

- ``cold``: the cache folder is empty (the first call after installing);
- ``warm``: the same call again with the cache filled (median of ``REPS`` calls);
- ``no cache``: ``jaxswim --no-cache ...`` (what every call cost before the cache; median).

Baselines: ``python -c "import jax"`` and ``python -c "import jaxswim"``. Commands:
``leading-order``, ``simulate`` (full steady state), ``optimize`` (Table I case (i) speed),
and a 1000-design ``sweep`` (10 x 10 x 10). Writes ``results/startup.json`` and prints a
markdown table. Target (issue "No silent wrong answers", item 6): a repeated
``jaxswim simulate`` under 4 s on 2 cores.

    python benchmarks/startup.py [REPS]
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def commands(tmp):
    return {
        "leading-order": ["leading-order", "--json"],
        "simulate": ["simulate", "--json"],
        "optimize": ["optimize", "--json"],
        "sweep (1000 designs)": ["sweep", "--case", "i", "--epsilon", "0.4", "--omega",
                                 "0.1:1:10:log", "--alpha", "1:20:10:log", "--delta", "1:3:10",
                                 "--out", os.path.join(tmp, "s.csv"), "--json"],
    }


def timed(argv, env):
    t0 = time.perf_counter()
    p = subprocess.run(argv, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({p.returncode}): {p.stderr.strip()}")
    return dt


def main(reps=3):
    tmp = tempfile.mkdtemp(prefix="jaxswim-startup-")
    cache = os.path.join(tmp, "cache")
    env = dict(os.environ, JAXSWIM_CACHE_DIR=cache)
    py = [sys.executable]
    out = dict(machine=dict(platform=platform.platform(), cpus=os.cpu_count(),
                            python=platform.python_version()), reps=reps, baselines={},
               commands={})
    try:
        for name, code in (("import jax", "import jax"), ("import jaxswim", "import jaxswim")):
            out["baselines"][name] = statistics.median(
                timed(py + ["-c", code], env) for _ in range(reps))
        for name, args in commands(tmp).items():
            shutil.rmtree(cache, ignore_errors=True)
            cold = timed(py + ["-m", "jaxswim", *args], env)
            warm = [timed(py + ["-m", "jaxswim", *args], env) for _ in range(reps)]
            none = [timed(py + ["-m", "jaxswim", "--no-cache", *args], env) for _ in range(reps)]
            out["commands"][name] = dict(cold=cold, warm=warm, no_cache=none,
                                         warm_median=statistics.median(warm),
                                         no_cache_median=statistics.median(none))
            r = out["commands"][name]
            print(f"{name}: cold {cold:.2f} s, warm {r['warm_median']:.2f} s, no cache "
                  f"{r['no_cache_median']:.2f} s", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "startup.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=2)
    lines = ["| command | first call (empty cache) [s] | repeated call (cache) [s] | "
             "without cache [s] | without / with cache |", "|---|---:|---:|---:|---:|"]
    for name, r in out["commands"].items():
        lines.append(f"| `jaxswim {name}` | {r['cold']:.2f} | {r['warm_median']:.2f} | "
                     f"{r['no_cache_median']:.2f} | {r['no_cache_median'] / r['warm_median']:.2f}x |")
    for name, t in out["baselines"].items():
        lines.append(f"| `python -c \"{name}\"` | | {t:.2f} | | |")
    print("\n".join(lines))
    print(f"(medians of {reps} fresh processes; wrote {path})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
