"""The engines' rates under two jax/jaxlib installations, side by side in one run.

jaxswim excludes jax/jaxlib 0.10.0-0.11.0, whose batched LAPACK kernels can deadlock XLA's
CPU runtime (docs/theory/steady-state.md, "A stall in jaxlib's CPU LAPACK kernels"). This
benchmark times the same workloads under this interpreter's jax (the pinned one) and under
another interpreter's (``--other PYTHON``, e.g. a virtual environment with jax 0.10.2, and
``PJRT_NPROC=1``: the guard jaxswim applies there), alternating fresh processes:

- the paper's swimmer: ``steady_state_batch`` of 1024 case-(i) designs (epsilon 0.4);
- the 16-link filament: ``steady_state_batch(Filament(16), ...)`` of 64 designs (epsilon 0.3).

Each process compiles once, then times ``--repeats`` warm calls (median). Writes
``results/jaxlib_versions.json`` and prints a table of designs/s and ratios.

    python benchmarks/jaxlib_versions.py --other /path/to/venv/bin/python [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
WORKER = r"""
import json, sys, time
import numpy as np
import jax, jaxswim as js
rng = np.random.default_rng(0)
n = 1024
paper = dict(omega=np.exp(rng.uniform(np.log(0.05), np.log(2.0), n)),
             alpha=np.exp(rng.uniform(0.0, np.log(30.0), n)), delta=rng.uniform(0.5, 5.0, n))
m = 64
fil = dict(sp=np.exp(rng.uniform(0.0, np.log(10.0), m)), mn=rng.uniform(0.5, 8.0, m),
           delta=10.0, epsilon=0.3)
work = {"paper swimmer (1024 designs)": (n, lambda: js.steady_state_batch("i", epsilon=0.4,
                                                                          chunk=n, **paper)),
        "16-link filament (64 designs)": (m, lambda: js.steady_state_batch(js.Filament(16),
                                                                          chunk=m, **fil))}
out = {"jax": jax.__version__}
for name, (size, f) in work.items():
    r = f()
    assert np.all(r["status"] == 0), name
    times = []
    for _ in range(int(sys.argv[1])):
        t0 = time.perf_counter(); f(); times.append(time.perf_counter() - t0)
    out[name] = size / float(np.median(times))
print(json.dumps(out))
"""


def run(python, repeats, extra_env):
    env = dict(os.environ, JAXSWIM_CACHE_DIR="off", **extra_env)
    p = subprocess.run([python, "-c", WORKER, str(repeats)], capture_output=True, text=True,
                       env=env, timeout=1800)
    if p.returncode:
        raise SystemExit(f"{python}: {p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--other", required=True, help="another interpreter with jaxswim installed")
    ap.add_argument("--other-env", default="PJRT_NPROC=1",
                    help="NAME=VALUE[,...] for the other interpreter (default PJRT_NPROC=1)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    other_env = dict(kv.split("=", 1) for kv in args.other_env.split(",") if kv)
    rows = {"this": [], "other": []}
    for _ in range(args.rounds):  # alternate, so that the machine's load hits both alike
        rows["this"].append(run(sys.executable, args.repeats, {}))
        rows["other"].append(run(args.other, args.repeats, other_env))
    names = [k for k in rows["this"][0] if k != "jax"]
    summary = {}
    print(f"| workload | jax {rows['this'][0]['jax']} designs/s | jax {rows['other'][0]['jax']} "
          f"({args.other_env}) designs/s | ratio |")
    print("|---|---:|---:|---:|")
    for name in names:
        a = statistics.median(r[name] for r in rows["this"])
        b = statistics.median(r[name] for r in rows["other"])
        summary[name] = {"this": a, "other": b, "ratio": a / b}
        print(f"| {name} | {a:.4g} | {b:.4g} | {a / b:.3f} |")
    (HERE / "results").mkdir(exist_ok=True)
    path = HERE / "results" / "jaxlib_versions.json"
    old = json.loads(path.read_text()).get("runs", []) if path.exists() else []
    out = {"this_jax": rows["this"][0]["jax"], "other_jax": rows["other"][0]["jax"],
           "other_env": args.other_env, "rounds": rows, "medians": summary,
           "load_average": os.getloadavg(), "cpus": os.cpu_count()}
    path.write_text(json.dumps({"runs": old + [out]}, indent=1))  # one entry per run


if __name__ == "__main__":
    main()
