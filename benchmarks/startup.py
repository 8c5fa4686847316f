"""Start-up time a CLI user feels: first and repeated calls, with and without the persistent
compilation cache and the stored traced programs (jaxswim._programs).

Every measurement is a fresh process (``python -m jaxswim ...``), wall time from start to
exit, on this machine, in one run:

- ``cold``: the cache folder is empty (the first call after installing);
- ``warm``: the same call again with the cache filled (median of ``REPS`` calls);
- ``no cache``: ``jaxswim --no-cache ...`` (neither compiled code nor traced programs).

Baselines, timed in the same run: ``python -c "import jax"`` and ``python -c "import
jaxswim"``. Commands: ``optimize`` (the main job: Table I case (i) speed), ``simulate``,
``leading-order``, ``filament`` (8 links, leading order), a 1024-design sweep of the 16-link
filament (32 x 32, epsilon 0.3) and a 32^3 sweep of the paper's swimmer. The targets of the
issue "Answers in seconds" are checked against ``import jax`` of the same run and written
with the measurements to ``results/startup.json``; a markdown table is printed.

    python benchmarks/startup.py [REPS]
"""

from __future__ import annotations

import importlib.metadata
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
        "optimize": ["optimize", "--json"],
        "simulate": ["simulate", "--json"],
        "leading-order": ["leading-order", "--json"],
        "filament": ["filament", "--links", "8", "--sp", "3", "--mn", "2", "--delta", "10",
                     "--json"],
        "sweep 16 links (1024 designs)": [
            "sweep", "--links", "16", "--sp", "0.5:8:32:log", "--mn", "1:4:32:log", "--delta",
            "10", "--epsilon", "0.3", "--out", os.path.join(tmp, "f.csv"), "--json"],
        "sweep paper 32^3": [
            "sweep", "--case", "i", "--epsilon", "0.4", "--omega", "0.1:1:32:log", "--alpha",
            "1:20:32:log", "--delta", "1:3:32", "--out", os.path.join(tmp, "s.csv"), "--json"],
    }


#: name -> (command, which time, limit over ``import jax`` in s, or designs/s at least)
TARGETS = {
    "optimize warm": ("optimize", "warm_median", 1.5),
    "optimize cold": ("optimize", "cold", 8.0),
    "simulate warm": ("simulate", "warm_median", 1.0),
    "leading-order warm": ("leading-order", "warm_median", 1.0),
    "filament warm": ("filament", "warm_median", 1.0),
}
RATES = {"sweep 16 links (1024 designs)": (1024, 400.0), "sweep paper 32^3": (32768, 1.2e4)}


def _versions():
    out = {}
    for name in ("jax", "jaxlib", "equinox", "diffrax", "optax"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def timed(argv, env, outputs=()):
    for o in outputs:  # a sweep refuses to overwrite its own output
        if os.path.exists(o):
            os.remove(o)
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
    env.pop("JAXSWIM_PROGRAMS", None)
    # as installed for a user: Python keeps the compiled bytecode of jaxswim's modules (this
    # project's sandbox sets PYTHONDONTWRITEBYTECODE, which re-compiles every module at
    # every import: about 0.2 s of an editable install's start-up)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    py = [sys.executable]
    out = dict(machine=dict(platform=platform.platform(), cpus=os.cpu_count(),
                            python=platform.python_version(),
                            load_average=os.getloadavg()),
               reps=reps, baselines={}, commands={}, targets={},
               versions=_versions())
    try:
        for name, code in (("import jax", "import jax"), ("import jaxswim", "import jaxswim")):
            out["baselines"][name] = statistics.median(
                timed(py + ["-c", code], env) for _ in range(2 * reps + 1))
        for name, args in commands(tmp).items():
            outs = [args[i + 1] for i, a in enumerate(args) if a == "--out"]
            shutil.rmtree(cache, ignore_errors=True)
            cold = timed(py + ["-m", "jaxswim", *args], env, outs)
            warm = [timed(py + ["-m", "jaxswim", *args], env, outs) for _ in range(reps)]
            none = [timed(py + ["-m", "jaxswim", "--no-cache", *args], env, outs)
                    for _ in range(reps)]
            out["commands"][name] = dict(cold=cold, warm=warm, no_cache=none,
                                         warm_median=statistics.median(warm),
                                         no_cache_median=statistics.median(none))
            r = out["commands"][name]
            print(f"{name}: cold {cold:.2f} s, warm {r['warm_median']:.2f} s, no cache "
                  f"{r['no_cache_median']:.2f} s", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    jax_s = out["baselines"]["import jax"]
    t = out["targets"]
    t["import jaxswim"] = dict(over_import_jax=out["baselines"]["import jaxswim"] - jax_s,
                               limit=0.3)
    for name, (cmd, which, limit) in TARGETS.items():
        t[name] = dict(over_import_jax=out["commands"][cmd][which] - jax_s, limit=limit)
    for v in t.values():
        v["met"] = v["over_import_jax"] <= v["limit"]
    for name, (n, rate) in RATES.items():
        got = n / out["commands"][name]["warm_median"]
        t[f"{name} warm, designs/s end to end"] = dict(rate=got, at_least=rate,
                                                        met=got >= rate)
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "startup.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=2)
    lines = ["| command | first call (empty cache) [s] | repeated call [s] | "
             "without cache [s] | without / with |", "|---|---:|---:|---:|---:|"]
    for name, r in out["commands"].items():
        lines.append(f"| `jaxswim {name}` | {r['cold']:.2f} | {r['warm_median']:.2f} | "
                     f"{r['no_cache_median']:.2f} | "
                     f"{r['no_cache_median'] / r['warm_median']:.2f}x |")
    for name, v in out["baselines"].items():
        lines.append(f"| `python -c \"{name}\"` | | {v:.2f} | | |")
    lines += ["", "| target | measured | limit | met |", "|---|---:|---:|---|"]
    for name, v in t.items():
        if "rate" in v:
            lines.append(f"| {name} | {v['rate']:.4g}/s | >= {v['at_least']:.4g}/s | "
                         f"{'yes' if v['met'] else 'no'} |")
        else:
            lines.append(f"| {name} | import jax + {v['over_import_jax']:.2f} s | "
                         f"+ {v['limit']:g} s | {'yes' if v['met'] else 'no'} |")
    table = "\n".join(lines)
    print(table)
    print(f"(medians of {reps} fresh processes; wrote {path})")
    guide = os.path.join(HERE, "..", "docs", "guides", "cli.md")
    begin, end = "<!-- startup:begin -->", "<!-- startup:end -->"
    with open(guide) as f:
        text = f.read()
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        load = ", ".join(f"{x:.2f}" for x in out["machine"]["load_average"])
        note = (f"\n\n(jax {out['versions']['jax']}, load average {load} at the start; "
                "`import jax` timed in the same run)")
        with open(guide, "w") as f:
            f.write(head + begin + "\n" + table + note + "\n" + end + rest.split(end, 1)[1])


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
