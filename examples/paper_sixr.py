"""DLCC of the paper's fixed 6R arm along its straight line, with the exact and the power-series SDRE.

Usage: python examples/paper_sixr.py [OUT_DIR]   (default out/; replaces out/sixr)
Writes OUT_DIR/sixr/summary.json, the DLCC records, the run at full load and figures 10-21.
Same as: dlcc paper sixr --out OUT_DIR --force
"""

import sys

from dlcc_pin.cli import main

sys.exit(main(["paper", "sixr", "--out", sys.argv[1] if len(sys.argv) > 1 else "out", "--force"]))
