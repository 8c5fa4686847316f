"""Gao's flexible swimmer in space: a magnetic head towing a flexible tail under a conical field.

The code is ``jaxswim/_experiments/conical.py`` (also ``jaxswim reproduce conical --out DIR``);
this script writes into this folder by default:

    python experiments/conical.py [--out DIR] [--links N] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("conical", os.path.dirname(os.path.abspath(__file__)))
