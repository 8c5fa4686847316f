"""Table II of Gutman & Or (2016): the model's predictions for five experimental

The code is ``jaxswim/_experiments/table2.py`` (also ``jaxswim reproduce table2 --out DIR``);
this script writes into this folder by default:

    python experiments/table2.py [--out DIR] [--help]
"""

import os

from jaxswim._experiments import script_main

if __name__ == "__main__":
    script_main("table2", os.path.dirname(os.path.abspath(__file__)))
