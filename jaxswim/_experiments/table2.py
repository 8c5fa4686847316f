"""Table II of Gutman & Or (2016): the model's predictions for five experimental
cargo-towing swimmers, with the leading-order model (as the paper) and the full nonlinear
steady state at each swimmer's own epsilon, beside the measured V and X.

    python experiments/table2.py [--out DIR] [--json]   (= jaxswim reproduce table2)

Writes table2.csv (one row per swimmer and model; speeds in µm/s, lengths in µm, k in
N m/rad). The paper's predicted columns are not reproduced here (withheld); instead the
paper's statements about each row are checked and reported as consistent or DIFFERS.
"""

from __future__ import annotations

import csv
import json
import os
import sys

COLUMNS = ["name", "case", "model", "epsilon", "delta", "omega", "V_alpha", "X_alpha",
           "delta_opt", "V_alpha_delta", "X_alpha_delta", "measured_V", "measured_X",
           "alpha_opt", "k_opt", "alpha_opt_delta", "k_opt_delta", "missing", "flags",
           "paper_claims"]


def rows(models=("leading-order", "full"), names=None, progress=None):
    from jaxswim import _predict

    out = []
    for model in models:
        for p in _predict.table2(model, names, progress=progress):
            d = p.as_json()
            d.update(model=model, epsilon=p.swimmer.epsilon, delta=p.swimmer.delta,
                     omega=p.omega, alpha_opt=p.alpha_opt, k_opt=p.k_opt,
                     alpha_opt_delta=p.alpha_opt_delta, k_opt_delta=p.k_opt_delta,
                     missing=" ".join(p.missing), flags="; ".join(p.flags)
                     + (p.unavailable if p.unavailable else ""),
                     paper_claims="; ".join(
                         f"{t} -> {dict([(True, 'consistent'), (False, 'DIFFERS'), (None, 'n/a')])[ok]}"
                         for t, ok in p.claims))
            out.append(d)
    return out


def write_csv(table, path):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in table:
            w.writerow(["" if r[k] is None else (repr(r[k]) if isinstance(r[k], float) else r[k])
                        for k in COLUMNS])
    return path


def _g(x, d=4):
    return "n/a" if x is None else f"{x:.{d}g}"


def show(table):
    print("Table II: model predictions (alpha optimal; delta_opt at the same physical values "
          "and f) beside the measurements")
    print("  speeds in µm/s, displacements per cycle in µm; gamma = 3; case (iii) swims head "
          "first (magnitudes shown)")
    head = (f"  {'swimmer':<9}{'case':<5}{'model':<14}{'V_a':>9}{'X_a':>9}{'d_opt':>8}"
            f"{'V_ad':>9}{'X_ad':>9}{'V meas':>9}{'X meas':>9}{'delta':>7}{'eps':>7}")
    print(head)
    by_name = {}
    for r in table:
        by_name.setdefault(r["name"], []).append(r)
    for name, rs in by_name.items():
        for r in rs:
            print(f"  {name:<9}{r['case']:<5}{r['model']:<14}{_g(r['V_alpha']):>9}"
                  f"{_g(r['X_alpha']):>9}{_g(r['delta_opt']):>8}{_g(r['V_alpha_delta']):>9}"
                  f"{_g(r['X_alpha_delta']):>9}{_g(r['measured_V']):>9}"
                  f"{_g(r['measured_X']):>9}{_g(r['delta']):>7}{_g(r['epsilon'], 3):>7}")
            if r["flags"]:
                print(f"      note: {r['flags']}")
        for claim in filter(None, rs[0]["paper_claims"].split("; ")):
            print(f"      paper ({rs[0]['model']}): {claim}")
        if len(rs) > 1:
            for claim in filter(None, rs[1]["paper_claims"].split("; ")):
                print(f"      paper ({rs[1]['model']}): {claim}")


def run(args):
    show_progress = (lambda m: print(f"  {m} ...", file=sys.stderr)) if sys.stderr.isatty() \
        else None
    table = rows(progress=show_progress)
    path = write_csv(table, os.path.join(args.out, "table2.csv"))
    if getattr(args, "json", False):
        print(json.dumps(table))
        return 0
    show(table)
    print(f"wrote {path}")
    return 0


#: the script's options beyond --out (``(flag, argparse kwargs)`` pairs)
EXTRA = ()
