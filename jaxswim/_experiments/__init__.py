"""The paper's figures and the project's experiments, in the library (``jaxswim reproduce
NAME``; ``experiments/NAME.py`` are thin scripts that call these). Each module has
``run(args)`` (``args.out``: the output folder, plus its ``EXTRA`` options) and writes its
PNG and CSV files there. Plotting needs matplotlib (``pip install 'jaxswim[plot]'``).

- ``fig2a``, ``fig2b``: Fig. 2 of Gutman & Or (2016);
- ``table2``: Table II, the real swimmers;
- ``stroke``: the stroke of a real swimmer;
- ``filament``: the N-link filament against Sp, and its stroke;
- ``profiles``, ``waveforms``, ``hydrodynamics``: the tail profiles, the field waveforms and
  the bead model's results (long runs: minutes to an hour on 2 cores);
- ``fit``: fitting a filament to measured speeds, and the calibration of the error bars;
- ``wall``: V(h) / V(infinity) near a no-slip wall;
- ``wall_space``: swimmers in space over the wall: their normal drift, tilt and trapping;
- ``conical``: Gao's flexible swimmer in space under a conical field;
- ``stability3d``: the planar stroke's stability in space over (Sp, Mn, epsilon).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

#: what ``jaxswim reproduce`` can draw besides ``table1``
NAMES = ("fig2a", "fig2b", "table2", "stroke", "filament", "profiles", "waveforms",
         "hydrodynamics", "fit", "wall", "wall_space", "conical", "stability3d")


def load(name: str):
    """The experiment module ``name`` (one of :data:`NAMES`), or ``ValueError``."""
    if name not in NAMES:
        raise ValueError(f"unknown experiment {name!r}: choose among {', '.join(NAMES)}")
    return importlib.import_module(f"{__name__}.{name}")


def parser(name: str, default_out: str) -> argparse.ArgumentParser:
    """The command line of experiment ``name``: ``--out`` and its ``EXTRA`` options."""
    mod = load(name)
    ap = argparse.ArgumentParser(prog=name, description=(mod.__doc__ or name).splitlines()[0])
    ap.add_argument("--out", default=default_out,
                    help=f"output folder (default: {default_out})")
    for flag, kwargs in mod.EXTRA:
        ap.add_argument(flag, **kwargs)
    return ap


def script_main(name: str, default_out: str, argv=None):
    """``experiments/NAME.py``: parse the options, run, exit (a one-line error with exit
    code 2 for bad input)."""
    args = parser(name, default_out).parse_args(argv)
    try:
        sys.exit(run(name, args))
    except ValueError as e:
        print(f"{name}: error: {e}", file=sys.stderr)
        sys.exit(2)


def run(name: str, args) -> int:
    """Run experiment ``name`` with ``args`` (a namespace with ``out``; missing options take
    their defaults)."""
    mod = load(name)
    if not os.path.isdir(args.out):
        raise ValueError(f"--out must be an existing folder; got --out={args.out!r}")
    defaults = vars(parser(name, args.out).parse_args([]))
    return mod.run(argparse.Namespace(**{**defaults, **vars(args)})) or 0
