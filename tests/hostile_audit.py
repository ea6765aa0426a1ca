"""Run the hostile-input audit of tests/test_hostile.py and print its table: per class, how many
inputs are handled well, weakly and badly (see that module's ``classify``), then every row that
is not good, with what happened.

    python tests/hostile_audit.py                     # this tree
    PYTHONPATH=/path/to/other/src python tests/hostile_audit.py   # another version of the code
"""

import sys
import tempfile
import warnings
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import test_hostile as audit  # noqa: E402


def main() -> int:
    warnings.simplefilter("ignore")
    counts: dict[str, Counter] = {}
    notes = []
    with tempfile.TemporaryDirectory() as tmp:
        base = audit.base_result(Path(tmp) / "base")
        for i, row in enumerate(audit.AUDIT):
            folder = Path(tmp) / f"row{i}"
            folder.mkdir()
            verdict, what = audit.attempt(row, folder, base)
            counts.setdefault(row.kind, Counter())[verdict] += 1
            if verdict != "good":
                notes.append(f"{verdict:<5} {row.kind}: {row.name}: {what}")
            print(f"{i + 1}/{len(audit.AUDIT)} {verdict} {row.name}", file=sys.stderr, flush=True)
    print("| class | inputs | good | weak | bad |\n|---|---|---|---|---|")
    total = Counter()
    for kind, c in counts.items():
        total += c
        print(f"| {kind} | {sum(c.values())} | {c['good']} | {c['weak']} | {c['bad']} |")
    print(f"| all | {sum(total.values())} | {total['good']} | {total['weak']} | {total['bad']} |")
    print("\n".join(notes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
