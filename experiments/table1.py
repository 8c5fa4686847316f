"""Reproduce Table I of Gutman & Or (2016): the nine leading-order optima (three cases x
{V with omega, alpha, delta free; X at alpha = alpha_v with omega, delta free; eta}).

Prints them beside the paper's printed values (case (i) only; cases (ii), (iii) are withheld)
with relative differences, and writes ``table1.csv`` in ``--out`` (default: this folder).
The same rows as ``jaxswim reproduce table1 [--out DIR]``.

    python experiments/table1.py [--out DIR]
"""

import argparse
import os
import sys

import jaxswim as js
from jaxswim._optimize import write_table1


def run(args):
    rows = js.table1(progress=lambda m: print(f"  {m} ...", file=sys.stderr))
    path = os.path.join(args.out, "table1.csv")
    write_table1(rows, path)
    for r in rows:
        paper = r["paper"] if isinstance(r["paper"], str) else f"{r['paper']:.6g}"
        print(f"  {r['case']:<5}{r['objective']:<8}{r['quantity']:<19}{r['model']:>14.6g}"
              f"{paper:>12}  {r['note']}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="Table I of Gutman & Or (2016)")
    ap.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)))
    sys.exit(run(ap.parse_args()))
