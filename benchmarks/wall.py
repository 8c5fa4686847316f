"""The planar swimmer over a wall: batch steady states with and without it, side by side.

The same designs are evaluated by ``jaxswim.steady_state_batch`` once with the stroke plane
over a no-slip wall (resistive-force theory with Katz & Blake's and Swan & Brady's
corrections, ``docs/theory/wall.md``) and once without, in one run, after compilation:

- the paper's swimmer, case (i), epsilon 0.4, gamma 3: ``N_PAPER`` designs with omega
  log-uniform in [0.05, 2], alpha log-uniform in [1, 30], delta uniform in [0.5, 5], the
  wall at ``h = 3`` (three cargo radii; every design clears it);
- the 16-link filament, epsilon 0.6: ``N_FILAMENT`` designs with sp uniform in [2, 6], mn
  in [1, 4], delta in [5, 20], the wall at ``h = 0.5`` tail lengths;
- the paper's swimmer with the interacting bead model (12 spheres per link, the drag
  tabulated at 16 bends; over the wall the Rotne-Prager-Blake mobility held in the plane,
  ``docs/theory/wall.md``, "Bead models over the wall"): ``N_PAPER`` designs drawn as for
  the first, the wall at ``h = 3``. The issue's target: at least 1000 designs/s over the
  wall.

Reported: designs/s (median of ``REPS`` calls), the ratio wall / no wall, the statuses, and
the median V over the wall relative to the bulk. Results go to
``benchmarks/results/wall.json`` and, as a table, to ``docs/benchmarks.md`` (between the
``wall`` markers).

Usage::

    python benchmarks/wall.py            # full run (about a minute)
    python benchmarks/wall.py --quick    # small sizes
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
from pathlib import Path

import numpy as np

import jaxswim as js

from _common import replace_section, source_info, timed  # benchmarks/_common.py

HERE = Path(__file__).resolve().parent
SEED = 20261224
REPS = 5


def designs(kind, n, rng):
    if kind == "paper":
        return dict(omega=np.exp(rng.uniform(np.log(0.05), np.log(2.0), n)),
                    alpha=np.exp(rng.uniform(0.0, np.log(30.0), n)),
                    delta=rng.uniform(0.5, 5.0, n), gamma=3.0, epsilon=0.4)
    return dict(sp=rng.uniform(2.0, 6.0, n), mn=rng.uniform(1.0, 4.0, n),
                delta=rng.uniform(5.0, 20.0, n), epsilon=0.6)


def measure(label, family, height, p, reps):
    out = {}
    for name, fam in (("no_wall", family), ("over_wall", dataclasses.replace(family,
                                                                         wall=height))):
        run = lambda fam=fam: js.steady_state_batch(fam, **p)["V"]  # noqa: E731
        med, times = timed(run, reps)
        res = js.steady_state_batch(fam, **p)
        n = len(res["V"])
        statuses = {js.RESULTS.name(int(c)): int(np.sum(res["status"] == c))
                    for c in np.unique(res["status"])}
        out[name] = dict(designs=n, median_s=med, times=times, designs_per_s=n / med,
                         statuses=statuses, V=np.asarray(res["V"]))
    ratio = out["over_wall"]["designs_per_s"] / out["no_wall"]["designs_per_s"]
    rel = float(np.median(out["over_wall"]["V"] / out["no_wall"]["V"]))
    for r in out.values():
        r.pop("V")
    print(f"{label}: {out['no_wall']['designs_per_s']:.4g} designs/s without the wall, "
          f"{out['over_wall']['designs_per_s']:.4g} over it ({ratio:.2f}x); median V/V_bulk "
          f"{rel:.4f}; statuses {out['over_wall']['statuses']}", flush=True)
    return dict(model=label, height=height, ratio=ratio, median_V_over_bulk=rel, **out)


def main(quick=False):
    rng = np.random.default_rng(SEED)
    n_paper, n_fil = (256, 64) if quick else (4096, 1024)
    rows = [measure("paper's swimmer, case (i)", js.PaperCase("i"), 3.0,
                    designs("paper", n_paper, rng), REPS),
            measure("16-link filament", js.Filament(16), 0.5,
                    designs("filament", n_fil, rng), REPS),
            measure("paper's swimmer, case (i), interacting beads (12 per link, table 16)",
                    js.PaperCase("i", hydrodynamics=js.Hydrodynamics("interacting", table=16)),
                    3.0, designs("paper", n_paper, rng), REPS)]
    out = dict(machine=dict(platform=platform.platform(), cpus=os.cpu_count(),
                            load_average=os.getloadavg()),
               source=source_info(HERE.parent / "jaxswim"), quick=quick, rows=rows)
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "wall.json").write_text(json.dumps(out, indent=2))
    lines = ["| model | designs | wall | no wall [designs/s] | over the wall [designs/s] | "
             "ratio | median V / V_bulk |", "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['model']} | {r['no_wall']['designs']} | h = {r['height']:g} | "
                     f"{r['no_wall']['designs_per_s']:.4g} | "
                     f"{r['over_wall']['designs_per_s']:.4g} | {r['ratio']:.2f} | "
                     f"{r['median_V_over_bulk']:.4f} |")
    table = "\n".join(lines)
    print(table)
    if not quick:
        replace_section(HERE.parent / "docs" / "benchmarks.md", "<!-- wall:begin -->",
                        "<!-- wall:end -->", table)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke test)")
    main(ap.parse_args().quick)
