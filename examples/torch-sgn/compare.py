"""Compare two predictors' rows of a diabench report.json, metric by metric.

    python examples/torch-sgn/compare.py REPORT.json [--a sgn] [--b torch] [--tolerance 1e-3]

Rows are matched by (family, regulation, horizon). For every metric the value and both
ends of its interval are compared, and so are the rows' ``own_gap`` shares and
reliability bins; the row counts (runs, events, frames, …) must be equal. Prints the
largest absolute difference per metric and exits 1 if any exceeds the tolerance (or a
row, a metric or a count differs), else 0. Plain Python: no numpy, no torch.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from typing import Any


def key(row: dict[str, Any]) -> tuple[str, str, str]:
    return (row["family"], row["regulation"], row["horizon"])


def numbers(row: dict[str, Any]) -> dict[str, list[float | None]]:
    """A row's comparable numbers by metric name: [value, ci_lo, ci_hi] per metric,
    own_gap's shares, the reliability bins flattened."""
    out: dict[str, list[float | None]] = {}
    for name, m in row["metrics"].items():
        ci = m.get("ci") or [None, None]
        out[name] = [m.get("value"), ci[0], ci[1]]
    for name, v in (row.get("own_gap") or {}).items():
        out[f"own_gap.{name}"] = [v]
    if "reliability" in row:
        out["reliability"] = [x for b in row["reliability"] for x in b]
    return out


def difference(a: float | None, b: float | None) -> float:
    """|a - b|; 0 when both are missing (null or NaN), infinite when one is."""
    missing = [x is None or (isinstance(x, float) and math.isnan(x)) for x in (a, b)]
    if all(missing):
        return 0.0
    if any(missing):
        return math.inf
    return abs(float(a) - float(b))


def compare(report: dict[str, Any], a: str, b: str) -> tuple[dict[str, float], list[str]]:
    """(max difference per metric, problems: rows, metrics or counts that differ)."""
    rows: dict[str, dict[tuple[str, str, str], dict[str, Any]]] = {a: {}, b: {}}
    for row in report["results"]:
        if row["predictor"] in rows:
            rows[row["predictor"]][key(row)] = row
    problems = []
    for p in (a, b):
        if not rows[p]:
            problems.append(f"no rows of predictor {p!r} in the report")
    for k in sorted(set(rows[a]) ^ set(rows[b])):
        problems.append(f"row {k} only in {a if k in rows[a] else b}")
    worst: dict[str, float] = defaultdict(float)
    for k in sorted(set(rows[a]) & set(rows[b])):
        ra, rb = rows[a][k], rows[b][k]
        if ra["counts"] != rb["counts"]:
            problems.append(f"row {k}: counts {ra['counts']} vs {rb['counts']}")
        na, nb = numbers(ra), numbers(rb)
        for name in sorted(set(na) | set(nb)):
            va, vb = na.get(name), nb.get(name)
            if va is None or vb is None or len(va) != len(vb):
                problems.append(f"row {k}: {name} is {va} vs {vb}")
                worst[name] = math.inf
                continue
            for x, y in zip(va, vb):
                worst[name] = max(worst[name], difference(x, y))
    return dict(worst), problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("report", help="a diabench report.json")
    parser.add_argument("--a", default="sgn", help="the reference predictor (default sgn)")
    parser.add_argument("--b", default="torch", help="the predictor to check (default torch)")
    parser.add_argument("--tolerance", type=float, default=1e-3)
    args = parser.parse_args()
    with open(args.report, encoding="utf-8") as f:
        report = json.load(f)
    worst, problems = compare(report, args.a, args.b)
    rows = sum(1 for r in report["results"] if r["predictor"] == args.a)
    print(f"{args.a} vs {args.b}: {rows} rows; largest |difference| per metric "
          f"(value and interval ends, every row)")
    failed = False
    for name in sorted(worst):
        over = worst[name] > args.tolerance
        failed |= over
        print(f"  {name:28s} {worst[name]:.3e}{'  > tolerance' if over else ''}")
    for p in problems:
        print(f"  mismatch: {p}")
    failed |= bool(problems)
    verdict = "FAIL" if failed else "ok"
    print(f"{verdict}: every difference {'not ' if failed else ''}within {args.tolerance:g}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
