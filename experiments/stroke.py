"""The stroke: a swimmer's shape at several phases of one period of its periodic steady state

The code is ``jaxswim/_experiments/stroke.py`` (also ``jaxswim reproduce stroke --out DIR``);
this script writes into this folder by default:

    python experiments/stroke.py [--out DIR] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("stroke", os.path.dirname(os.path.abspath(__file__)))
