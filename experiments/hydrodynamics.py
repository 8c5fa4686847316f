"""Cargo-tail hydrodynamic interaction against resistive-force theory (issue 14, first part).

The code is ``jaxswim/_experiments/hydrodynamics.py`` (also ``jaxswim reproduce hydrodynamics --out DIR``);
this script writes into this folder by default:

    python experiments/hydrodynamics.py [--out DIR] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("hydrodynamics", os.path.dirname(os.path.abspath(__file__)))
