"""The magnetic filament with a cargo (``Chain.filament``): the analogue of Dreyfus et al.,

The code is ``jaxswim/_experiments/filament.py`` (also ``jaxswim reproduce filament --out DIR``);
this script writes into this folder by default:

    python experiments/filament.py [--out DIR] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("filament", os.path.dirname(os.path.abspath(__file__)))
