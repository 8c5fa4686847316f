"""The one design solver against the optimisers it replaced: every result that was right is
unchanged, and what the mixed problems give.

Re-runs, with today's code, the optima recorded by the three former optimisers and compares
them with the recorded values (relative differences; the issue's bar is 1e-6):

- Table I, the nine leading-order optima (``experiments/table1.csv``);
- the profile optima for N = 8, 16, 32 (``benchmarks/results/profiles.json``: V and gain);
- the waveform gains of case (i), leading order, peak and RMS bounds, K = 3, 7
  (``experiments/waveforms.csv``);
- Newton against L-BFGS on the Table I problems (``benchmarks/results/optimize_methods.json``):
  the same optimum, iterations of each.

Then times the mixed problems (profiles with sp, profiles with the waveform) and, for every
drag model, the profile optimum against a fresh evaluation of its design.

    python benchmarks/design_problem.py [--quick]

Writes ``benchmarks/results/design_problem.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import time


HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def rel(a, b):
    return abs(float(a) - float(b)) / max(abs(float(b)), 1e-300)


def table1_rows():
    import jaxswim as js

    with open(os.path.join(ROOT, "experiments", "table1.csv")) as f:
        old = {(r["case"], r["objective"], r["quantity"]): float(r["model"])
               for r in csv.DictReader(f)}
    t = time.perf_counter()
    new = js.table1()
    seconds = time.perf_counter() - t
    out = [dict(case=r["case"], objective=r["objective"], quantity=r["quantity"],
                recorded=old[(r["case"], r["objective"], r["quantity"])], now=r["model"],
                rel_diff=rel(r["model"], old[(r["case"], r["objective"], r["quantity"])]))
           for r in new if (r["case"], r["objective"], r["quantity"]) in old]
    return out, seconds


def profile_rows(links):
    import jaxswim as js

    with open(os.path.join(HERE, "results", "profiles.json")) as f:
        old = json.load(f)["per_N"]
    out = []
    for n in links:
        t = time.perf_counter()
        r = js.optimize("V", links=n, free="stiffness,magnetisation")
        rec = old[str(n)]["gradient"]
        out.append(dict(links=n, V=r.V, gain=r.gain, recorded_V=rec["V"],
                        recorded_gain=rec["gain"], rel_diff_V=rel(r.V, rec["V"]),
                        iterations=r.iterations, recorded_iterations=rec["iterations"],
                        seconds=time.perf_counter() - t))
    return out


def waveform_rows(Ks):
    import jaxswim as js
    from jaxswim._experiments.waveforms import CASE_I  # the design the recorded rows used

    with open(os.path.join(ROOT, "experiments", "waveforms.csv")) as f:
        old = {(r["constraint"], int(r["K"])): float(r["gain"]) for r in csv.DictReader(f)
               if r["system"] == "case i" and r["model"] == "leading-order"
               and r["parity"] == "all"}
    out = []
    for constraint in ("peak", "rms"):
        for K in Ks:
            t = time.perf_counter()
            r = js.optimize("V", "i", waveform=K, constraint=constraint, fix=CASE_I,
                            n_starts=4, throw=False)
            out.append(dict(constraint=constraint, K=K, gain=r.gain,
                            recorded_gain=old[(constraint, K)],
                            rel_diff=rel(r.gain, old[(constraint, K)]), status=r.status,
                            seconds=time.perf_counter() - t))
    return out


def newton_rows():
    import jaxswim as js

    with open(os.path.join(HERE, "results", "optimize_methods.json")) as f:
        old = json.load(f)["rows"]
    out = []
    for row in old:
        if row["model"] != "leading-order":
            continue
        r = {m: js.optimize(row["objective"], row["case"], fix=row["fix"], method=m,
                            throw=False) for m in ("lbfgs", "newton")}
        out.append(dict(case=row["case"], objective=row["objective"], fix=row["fix"],
                        value=r["newton"].value, recorded=row["newton"]["value"],
                        rel_diff=rel(r["newton"].value, row["newton"]["value"]),
                        lbfgs_vs_newton=rel(r["lbfgs"].value, r["newton"].value),
                        iterations={m: r[m].iterations for m in r},
                        recorded_iterations={m: row[m]["iterations"] for m in r}))
    return out


def mixed_rows(links):
    import jaxswim as js

    out = {}
    for name, kw in (("profiles+sp", dict(free="stiffness,magnetisation,sp")),
                     ("profiles+waveform5", dict(free="stiffness,magnetisation", waveform=5))):
        t = time.perf_counter()
        r = js.optimize("V", links=links, **kw)
        out[name] = dict(V=r.V, gain=r.gain, converged=r.converged,
                         seconds=time.perf_counter() - t)
    return out


def drag_rows(links):
    import jaxswim as js

    out = {}
    for kind in ("rft", "beads", "interacting"):
        fam = js.Filament(links, js.Hydrodynamics(kind, beads=4) if kind != "rft" else "rft")
        t = time.perf_counter()
        r = js.optimize("V", fam, free="stiffness,magnetisation")
        fresh = float(js.leading_order(r.chain()).V)
        out[kind] = dict(V=r.V, fresh_V=fresh, rel_diff=rel(r.V, fresh), gain=r.gain,
                         seconds=time.perf_counter() - t)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 8 only, K = 3 only")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "design_problem.json"))
    args = ap.parse_args()
    import jax

    t0 = time.perf_counter()
    res = dict(machine=dict(platform=platform.platform(), cpus=os.cpu_count(),
                            jax=jax.__version__))
    res["table1"], res["table1_seconds"] = table1_rows()
    print(f"Table I: max rel diff {max(r['rel_diff'] for r in res['table1']):.2e} over "
          f"{len(res['table1'])} numbers ({res['table1_seconds']:.0f} s)")
    res["profiles"] = profile_rows((8,) if args.quick else (8, 16, 32))
    for r in res["profiles"]:
        print(f"profiles N={r['links']}: gain {r['gain']:.4f} (recorded "
              f"{r['recorded_gain']:.4f}), rel diff V {r['rel_diff_V']:.2e}")
    res["waveforms"] = waveform_rows((3,) if args.quick else (3, 7))
    for r in res["waveforms"]:
        print(f"waveform {r['constraint']} K={r['K']}: gain {r['gain']:.6f} (recorded "
              f"{r['recorded_gain']:.6f}), rel diff {r['rel_diff']:.2e}")
    res["newton"] = newton_rows()
    for r in res["newton"]:
        print(f"Newton {r['case']} {r['objective']}: rel diff {r['rel_diff']:.2e}, "
              f"iterations {r['iterations']} (recorded {r['recorded_iterations']})")
    res["mixed"] = mixed_rows(8 if args.quick else 16)
    res["drag_models"] = drag_rows(3)
    for k, v in {**res["mixed"], **res["drag_models"]}.items():
        print(f"{k}: {v}")
    res["seconds"] = time.perf_counter() - t0
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(res, f, indent=1, default=float)
    os.replace(tmp, args.out)
    print(f"wrote {args.out} ({res['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
