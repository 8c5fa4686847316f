"""Swimmers in space over a wall: the normal drift, the tilt and the trapping height.

The code is ``jaxswim/_experiments/wall_space.py`` (also ``jaxswim reproduce wall_space --out DIR``);
this script writes into this folder by default:

    python experiments/wall_space.py [--out DIR] [--quick] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("wall_space", os.path.dirname(os.path.abspath(__file__)))
