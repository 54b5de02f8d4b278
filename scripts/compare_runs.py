#!/usr/bin/env python3
"""Compare the results of two vbi runs (or two trees of runs).

    scripts/compare_runs.py BEFORE AFTER [--rtol R] [--ignore KEY ...]

BEFORE and AFTER are output directories of `vbi run` (with summary.json and
history.csv), or directories holding such directories (compared by name).

summary.json is compared value by value (parsed JSON, key order ignored):
every key present BEFORE must be present AFTER with an equal value (bitwise
equal numbers with --rtol 0, the default; otherwise |a-b| <= rtol*max(|a|,|b|)).
Keys only AFTER are listed as additions (not failures). `wall_time_s` and
`coupling.warnings`-free timing fields are ignored; add more with --ignore
(dotted paths, `*` matches any list index or key).

history.csv is compared column by column, by header name: every column of
BEFORE must exist AFTER with the same number of rows and equal values (with
--rtol, |a-b| <= rtol * the column's peak |value|, so that values near zero
are judged against the signal, not against themselves); each differing column
is listed with max |a-b| / peak.

Exit status 0 when everything matches, 1 otherwise; a table of the largest
differences is printed either way.
"""
import argparse
import csv
import json
import math
import sys
from pathlib import Path

DEFAULT_IGNORE = ["wall_time_s", "vbi_version"]


def matches(path, patterns):
    for p in patterns:
        a, b = p.split("."), path.split(".")
        if len(a) == len(b) and all(x == "*" or x == y for x, y in zip(a, b)):
            return True
    return False


def close(a, b, rtol):
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if a == b:
            return True
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            return True
        return rtol > 0 and abs(a - b) <= rtol * max(abs(a), abs(b))
    return a == b


def rel(a, b):
    try:
        d = abs(a - b)
        s = max(abs(a), abs(b))
        return d / s if s > 0 else d
    except TypeError:
        return float("inf")


def walk(a, b, path, out, rtol, ignore):
    if matches(path, ignore):
        return
    if isinstance(a, dict):
        if not isinstance(b, dict):
            out["diff"].append((path, a, b, float("inf")))
            return
        for k in a:
            p = f"{path}.{k}" if path else k
            if k not in b:
                if not matches(p, ignore):
                    out["missing"].append(p)
            else:
                walk(a[k], b[k], p, out, rtol, ignore)
        for k in b:
            if k not in a:
                out["added"].append(f"{path}.{k}" if path else k)
    elif isinstance(a, list):
        if not isinstance(b, list) or len(a) != len(b):
            out["diff"].append((path, f"list[{len(a)}]", f"{type(b).__name__}[{len(b) if isinstance(b, list) else '-'}]", float("inf")))
            return
        for i, (x, y) in enumerate(zip(a, b)):
            walk(x, y, f"{path}.{i}", out, rtol, ignore)
    else:
        if not close(a, b, rtol):
            out["diff"].append((path, a, b, rel(a, b) if isinstance(a, (int, float)) and isinstance(b, (int, float)) else float("inf")))


def read_csv(p):
    with open(p, newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    ragged = sum(1 for r in body if len(r) != len(head))
    cols = {h: [] for h in head}
    for r in body:
        for h, v in zip(head, r):
            cols[h].append(v)
    return head, cols, ragged, len(body)


def num(v):
    try:
        return float(v)
    except ValueError:
        return v


def compare_run(before, after, rtol, ignore):
    ok = True
    report = []
    sb, sa = before / "summary.json", after / "summary.json"
    if sb.exists():
        out = {"diff": [], "missing": [], "added": []}
        walk(json.load(open(sb)), json.load(open(sa)), "", out, rtol, ignore)
        if out["diff"] or out["missing"]:
            ok = False
        worst = sorted(out["diff"], key=lambda d: -d[3])[:8]
        report.append(f"  summary.json: {len(out['diff'])} differing values, {len(out['missing'])} missing keys, {len(out['added'])} added keys")
        for p, a, b, r in worst:
            report.append(f"    {p}: {a!r} -> {b!r} (rel {r:.3e})")
        for p in out["missing"][:8]:
            report.append(f"    missing: {p}")
        if out["added"]:
            report.append(f"    added: {', '.join(out['added'][:12])}{' …' if len(out['added']) > 12 else ''}")
    hb, ha = before / "history.csv", after / "history.csv"
    if hb.exists():
        head_b, cb, rag_b, nb = read_csv(hb)
        head_a, ca, rag_a, na = read_csv(ha)
        report.append(f"  history.csv: {nb} / {na} rows, ragged rows {rag_b} / {rag_a}, columns {len(head_b)} / {len(head_a)}")
        worst = 0.0
        bad_cols = []
        for h in head_b:
            if h not in ca:
                bad_cols.append(f"{h} (missing)")
                ok = False
                continue
            x, y = cb[h], ca[h]
            if len(x) != len(y):
                bad_cols.append(f"{h} (length {len(x)} vs {len(y)})")
                ok = False
                continue
            xs, ys = [num(u) for u in x], [num(v) for v in y]
            floats = all(isinstance(u, float) for u in xs + ys)
            if floats:
                finite = [abs(u) for u in xs if math.isfinite(u)]
                peak = max(finite, default=0.0)
                d = max((abs(u - v) for u, v in zip(xs, ys) if math.isfinite(u) and math.isfinite(v)), default=0.0)
                nan_mismatch = any(math.isnan(u) != math.isnan(v) for u, v in zip(xs, ys))
                w = d / peak if peak > 0 else d
                if nan_mismatch or (d > 0 and w > rtol):
                    bad_cols.append(f"{h} (max |Δ|/peak {w:.3e})")
                    ok = False
                elif d > 0:
                    bad_cols.append(f"{h} (max |Δ|/peak {w:.3e}, within)")
            else:
                if xs != ys:
                    bad_cols.append(f"{h} (text differs)")
                    ok = False
                w = 0.0
            worst = max(worst, w)
        if bad_cols:
            report.append("    differing columns: " + ", ".join(bad_cols[:14]))
        added = [h for h in head_a if h not in cb]
        if added:
            report.append(f"    added columns: {', '.join(added)}")
    return ok, report


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--rtol", type=float, default=0.0)
    ap.add_argument("--ignore", action="append", default=[])
    a = ap.parse_args()
    ignore = DEFAULT_IGNORE + a.ignore
    if (a.before / "summary.json").exists() or (a.before / "history.csv").exists():
        pairs = [(a.before.name, a.before, a.after)]
    else:
        pairs = [(d.name, d, a.after / d.name) for d in sorted(a.before.iterdir()) if d.is_dir()]
    all_ok = True
    for name, b, af in pairs:
        if not af.exists():
            print(f"{name}: MISSING in {a.after}")
            all_ok = False
            continue
        ok, rep = compare_run(b, af, a.rtol, ignore)
        all_ok &= ok
        print(f"{name}: {'identical' if ok else 'DIFFERENT'}{'' if a.rtol == 0 else f' (rtol {a.rtol:g})'}")
        print("\n".join(rep))
    sys.exit(0 if all_ok else 1)


if __name__ == "__main__":
    main()
