"""Fig. 2(a) of Gutman & Or (2016): X, V and eta against the frequency omega for

The code is ``jaxswim/_experiments/fig2a.py`` (also ``jaxswim reproduce fig2a --out DIR``);
this script writes into this folder by default:

    python experiments/fig2a.py [--out DIR] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("fig2a", os.path.dirname(os.path.abspath(__file__)))
