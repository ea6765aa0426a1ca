"""DLCC of the paper's fixed 6R arm along its straight line, exact and power-series SDRE.

Usage: python examples/paper_sixr.py [OUT_DIR]   (default out/)
Writes out/sixr/summary.json, the DLCC records, the run at full load and figures 10-21.
"""

import json
import sys

from dlcc_pin import paper

out = sys.argv[1] if len(sys.argv) > 1 else "out"
summary = paper.reproduce("sixr", out, controllers=("exact", "series"))
for kind, result in summary["results"].items():
    print(f"{kind}: DLCC = {result['dlcc_kg']:.3f} kg, bound by "
          f"{json.dumps(result['binding'])} (paper: {summary['paper']['dlcc_kg']} kg)")
