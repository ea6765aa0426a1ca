"""DLCC of the paper's two-link arm on a wheeled base along the 1 m square, with the ZMP constraint.

Usage: python examples/paper_mobile.py [OUT_DIR]   (default out/)
Writes out/mobile/summary.json, the DLCC records, the run at full load and figures 4-9.
"""

import json
import sys

from dlcc_pin import paper

out = sys.argv[1] if len(sys.argv) > 1 else "out"
summary = paper.reproduce("mobile", out, controllers=("exact", "series"))
for kind, result in summary["results"].items():
    print(f"{kind}: DLCC = {result['dlcc_kg']:.3f} kg, bound by "
          f"{json.dumps(result['binding'])} (paper: {summary['paper']['dlcc_kg']} kg)")
