"""The command line of every experiment script: ``--out DIR`` (default: this folder), any
extra options, and a one-line error with exit code 2 for bad input."""

import argparse
import os
import sys


def script_main(run, doc, extra=()):
    """Parse ``--out`` (and ``extra``: ``(flag, kwargs)`` pairs), call ``run(args)``, exit."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)),
                    help="output folder (default: the experiments folder)")
    for flag, kwargs in extra:
        ap.add_argument(flag, **kwargs)
    try:
        sys.exit(run(ap.parse_args()))
    except ValueError as e:
        print(f"{os.path.basename(sys.argv[0])}: error: {e}", file=sys.stderr)
        sys.exit(2)
