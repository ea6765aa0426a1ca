"""DLCC of the paper's fixed 6R arm along its straight line, as written, with the exact and the
power-series SDRE.

Usage: python examples/paper_sixr.py [OUT_DIR]   (default out/; replaces out/sixr)
Writes OUT_DIR/sixr/: the paper-faithful runs (eq. 20 without feedforward, the weight scale
fitted to the paper's DLCC) with both controllers, the variants, figures 10-21 and the weight fit's
figure, and summary.json (fitted scale, predictions, variants).
Same as: dlcc paper sixr --out OUT_DIR --force
"""

import sys

from dlcc_pin.cli import main

sys.exit(main(["paper", "sixr", "--out", sys.argv[1] if len(sys.argv) > 1 else "out", "--force"]))
