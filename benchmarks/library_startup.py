"""Start-up time of a library call in a fresh process: ``js.steady_state(model)`` with its
default ``throw=True``, against the same call with the error check inside the compiled
program (as it was before 2026-12-22: ``raise_if_failed(..., throw=True)`` under ``jit``).

JAX's persistent compilation cache does not store a program that holds a host callback, and
the error check is one (``eqx.branched_error_if``). So with the check inside, every new
process compiled the steady state afresh; with the check made in Python after the call, the
second process loads the compiled program. Every measurement is a fresh process
(``python -c ...``), wall time from start to exit, with ``jaxswim.enable_compilation_cache``
on a folder that is empty for the first call (``cold``) and filled for the next ``REPS``
(``warm``, median). Baseline in the same run: ``python -c "import jaxswim"``. Models: the
paper's swimmer (case i) and a 16-link filament, both at their default collocation.
Writes ``results/library_startup.json`` and the table of docs/benchmarks.md, "Start-up of a
library call".

    python benchmarks/library_startup.py [REPS]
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
from pathlib import Path

from _common import replace_section, source_info

HERE = Path(__file__).resolve().parent

MODELS = {
    "paper swimmer, case (i)":
        'js.Swimmer.nondimensional("i", omega=0.5, alpha=10.0, delta=2.0, gamma=3.0, '
        'epsilon=0.4)',
    "16-link filament": "js.Chain.filament(16, 3.0, 2.0, 10.0, epsilon=0.3)",
}
CALLS = {
    "steady_state (check in Python)": "ss = js.steady_state(model)",
    "check inside the program (before)": (
        "import equinox as eqx\n"
        "from jaxswim._collocation import _collocation_jit, single_design\n"
        "from jaxswim._metrics import raise_if_failed\n"
        "cfg, sw = js.Collocation(), single_design(model, 'steady_state')\n"
        "n = cfg.nodes_for(sw.epsilon, sw.waveform)\n"
        "ss = eqx.filter_jit(lambda s: raise_if_failed(_collocation_jit(s, cfg, n), True))(sw)"),
}


def script(cache, model, call):
    return (f"import jaxswim as js\njs.enable_compilation_cache({cache!r})\nmodel = {model}\n"
            f"{call}\nassert ss.status_name() == 'converged', ss.reason()\nprint(float(ss.V))")


def timed(code, env):
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"the benchmark's process failed ({p.returncode}): {p.stderr[-2000:]}")
    return dt, float(p.stdout.split()[-1])


def main(reps=3):
    tmp = tempfile.mkdtemp(prefix="jaxswim-library-startup-")
    env = dict(os.environ)
    for k in ("JAXSWIM_PROGRAMS", "JAXSWIM_CACHE_DIR", "PYTHONDONTWRITEBYTECODE"):
        env.pop(k, None)
    out = dict(machine=dict(platform=platform.platform(), cpus=os.cpu_count(),
                            python=platform.python_version(),
                            load_average=os.getloadavg()),
               source=source_info(HERE.parent / "jaxswim"), reps=reps, results={})
    try:
        out["import jaxswim"] = statistics.median(
            timed("import jaxswim\nprint(0.0)", env)[0] for _ in range(2 * reps + 1))
        for mname, model in MODELS.items():
            for cname, call in CALLS.items():
                cache = os.path.join(tmp, "cache")
                shutil.rmtree(cache, ignore_errors=True)
                code = script(cache, model, call)
                cold, V = timed(code, env)
                warm = [timed(code, env) for _ in range(reps)]
                assert all(v == V for _, v in warm)
                r = dict(cold=cold, warm=[t for t, _ in warm],
                         warm_median=statistics.median(t for t, _ in warm), V=V)
                out["results"][f"{mname} | {cname}"] = r
                print(f"{mname}, {cname}: cold {cold:.2f} s, warm {r['warm_median']:.2f} s",
                      flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    (HERE / "results").mkdir(exist_ok=True)
    path = HERE / "results" / "library_startup.json"
    path.write_text(json.dumps(out, indent=2))
    lines = ["| model | call | first process (empty cache) [s] | next processes [s] |",
             "|---|---|---:|---:|"]
    for key, r in out["results"].items():
        m, c = key.split(" | ")
        lines.append(f"| {m} | {c} | {r['cold']:.2f} | {r['warm_median']:.2f} |")
    lines.append(f"| `python -c \"import jaxswim\"` | | | {out['import jaxswim']:.2f} |")
    load = ", ".join(f"{x:.2f}" for x in out["machine"]["load_average"])
    table = "\n".join(lines) + (
        f"\n\n(medians of {reps} fresh processes after the first; {out['machine']['cpus']} "
        f"CPUs, load average {load} at the start; commit "
        f"{(out['source']['git_commit'] or '?')[:7]}; `results/library_startup.json`)")
    print(table)
    replace_section(HERE.parent / "docs" / "benchmarks.md", "<!-- library-startup:begin -->",
                    "<!-- library-startup:end -->", table)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
