"""Optimal stiffness and magnetisation profiles of a flexible magnetic tail (issue 13).

The code is ``jaxswim/_experiments/profiles.py`` (also ``jaxswim reproduce profiles --out DIR``);
this script writes into this folder by default:

    python experiments/profiles.py [--out DIR] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("profiles", os.path.dirname(os.path.abspath(__file__)))
