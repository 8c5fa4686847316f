"""Fig. 2(b) of Gutman & Or (2016): contours of the mean speed at the speed-optimal frequency,

The code is ``jaxswim/_experiments/fig2b.py`` (also ``jaxswim reproduce fig2b --out DIR``);
this script writes into this folder by default:

    python experiments/fig2b.py [--out DIR] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("fig2b", os.path.dirname(os.path.abspath(__file__)))
