#!/usr/bin/env python3
"""Dev helper: the validation ablation table of docs/REPRODUCTION.md (issue 7) from the outputs
of scripts/issue7_ablate.sh. Usage: scripts/issue7_table.py BETA1.md[,MORE.md] BETA3.md[,MORE.md]
(comma-separated lists of the script's outputs; the first setting's variants set the row order)."""
import re
import sys


def parse(files):
    d = {}
    for f in files.split(","):
        v = None
        for line in open(f):
            m = re.match(r"### (\S+) ", line)
            if m:
                v = m.group(1)
                d.setdefault(v, {})
            elif line.startswith("| ") and v:
                c = [x.strip() for x in line.strip().strip("|").split("|")]
                d[v][c[0]] = c
    return d


def cells(d, v):
    if v not in d:
        return ["—"] * 5
    m, dr, r = d[v]["META"], d[v]["DR"], d[v]["RANDOM"]
    return [f"{m[1]} → {m[4]}", m[3], f"{m[5]} ({m[6]})", dr[5], r[4]]


a, b = parse(sys.argv[1]), parse(sys.argv[2])
print("| variant | β=1 META start → end | dip | gain (seeds up) | DR gain | RANDOM end "
      "| β=3 META start → end | dip | gain (seeds up) | DR gain | RANDOM end |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for v in a:
    print("| " + v + " | " + " | ".join(cells(a, v) + cells(b, v)) + " |")
