"""Optimal field waveforms against the best sinusoid (issue 12).

The code is ``jaxswim/_experiments/waveforms.py`` (also ``jaxswim reproduce waveforms --out DIR``);
this script writes into this folder by default:

    python experiments/waveforms.py [--out DIR] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("waveforms", os.path.dirname(os.path.abspath(__file__)))
