"""Is the planar stroke stable in space? The out-of-plane Floquet multipliers over (Sp, Mn, epsilon).

The code is ``jaxswim/_experiments/stability3d.py`` (also ``jaxswim reproduce stability3d --out DIR``);
this script writes into this folder by default:

    python experiments/stability3d.py [--out DIR] [--links N] [--points N] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("stability3d", os.path.dirname(os.path.abspath(__file__)))
