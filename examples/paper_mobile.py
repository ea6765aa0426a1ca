"""DLCC of the paper's two-link arm on a wheeled base along the 1 m square (ZMP included), as
written, with the exact and the power-series SDRE.

Usage: python examples/paper_mobile.py [OUT_DIR]   (default out/; replaces out/mobile)
Writes OUT_DIR/mobile/: the paper-faithful runs (eq. 20 without feedforward, the weight scale
fitted to the paper's DLCC) with both controllers, the variants, figures 4-9 and the weight fit's
figure, and summary.json (fitted scale, predictions, variants).
Same as: dlcc paper mobile --out OUT_DIR --force
"""

import sys

from dlcc_pin.cli import main

sys.exit(main(["paper", "mobile", "--out", sys.argv[1] if len(sys.argv) > 1 else "out", "--force"]))
