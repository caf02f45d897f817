"""Compare two sweep ``runs.csv`` files cell by cell (as text), ignoring the timing/memory/worker columns.

    python benchmarks/compare_runs_csv.py A/runs.csv B/runs.csv     # exit 0: the same apart from TIMING_COLUMNS

The ignored columns are :data:`pointstyle.apps.sweep.TIMING_COLUMNS` (wall times, peak RSS and the worker's
host:pid), which depend on the machine, the executor and the moment, not on the settings.
"""

import csv
import sys

from pointstyle.apps.sweep import TIMING_COLUMNS


def main(a_path: str, b_path: str) -> int:
    a, b = (list(csv.DictReader(open(p, newline=""))) for p in (a_path, b_path))
    ca, cb = list(a[0]) if a else [], list(b[0]) if b else []
    print("same columns:", ca == cb, "| rows:", len(a), len(b), "| same keys in order:",
          [r["key"] for r in a] == [r["key"] for r in b])
    ign = [c for c in ca if c in TIMING_COLUMNS]
    cmp = [c for c in ca if c not in ign]
    print("ignored:", ", ".join(ign))
    bad = [(r["key"], c, r[c], s[c]) for r, s in zip(a, b) for c in cmp if r[c] != s[c]]
    print(f"compared {len(cmp)} columns x {len(a)} rows = {len(cmp) * len(a)} cells, differing: {len(bad)}")
    for x in bad:
        print("  DIFF", *x)
    print(f"{'key':18s}" + "".join(f"{c:>20s}" for c in ign))
    for r, s in zip(a, b):
        print(f"{r['key']:18s}" + "".join(f"{(r[c][:8] + ' | ' + s[c][:8]):>20s}" for c in ign))
    return 1 if bad or ca != cb or len(a) != len(b) else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
