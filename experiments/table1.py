"""Reproduce Table I of Gutman & Or (2016): the nine leading-order optima (three cases x
{V with omega, alpha, delta free; X at alpha = alpha_v with omega, delta free; eta}).

Prints them beside the paper's printed values (case (i) only; cases (ii), (iii) are withheld)
with relative differences, and writes ``table1.csv`` in ``--out`` (default: this folder).
Equivalent to ``jaxswim reproduce table1 [--out DIR]``.

    python experiments/table1.py [--out DIR] [--json]
"""

import os
import sys

from jaxswim._cli import main

if __name__ == "__main__":
    argv = sys.argv[1:]
    if "--out" not in argv and not any(a.startswith("--out=") for a in argv):
        argv += ["--out", os.path.dirname(os.path.abspath(__file__))]
    sys.exit(main(["reproduce", "table1", *argv]))
