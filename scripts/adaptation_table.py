#!/usr/bin/env python3
"""Dev helper: the test-task table of docs/REPRODUCTION.md (issue 7) from experiments' tables.md.
Usage: scripts/issue7_test_table.py LABEL=DIR[:FINETUNING] ... e.g.
  scripts/issue7_test_table.py "1=runs/paper10:paper" "1=runs/issue7/test-beta1:plus"
Rows: per task, per policy, per experiment: start, dip, 10,000-step return ± CI over seeds,
gain ± CI (seeds up), and the scripted reference."""
import re
import sys


def read(path):
    tasks, task, section = {}, None, None
    for line in open(path):
        m = re.match(r"## .*fine-tuning on task (\d+)|## Fine-tuning on task (\d+)", line)
        if m:
            task = int(m.group(1) or m.group(2))
            tasks[task] = {"main": {}, "adapt": {}, "scripted": None}
            section = None
            continue
        if task is None:
            continue
        if line.startswith("| Policy | 0 steps"):
            section = "main"
            head = [x.strip() for x in line.strip().strip("|").split("|")]
            tasks[task]["end"] = len(head) - 1 - head[::-1].index("10,000 steps")
        elif line.startswith("| Policy | start"):
            section = "adapt"
        elif line.startswith("| Policy | IQM") or line.startswith("| Reference"):
            section = None
        c = [x.strip() for x in line.strip().strip("|").split("|")]
        if line.startswith("| scripted"):
            tasks[task]["scripted"] = c[1].split(" ")[0]
        elif section and line.startswith("| ") and c[0] in ("META", "DR", "RANDOM"):
            tasks[task][section][c[0]] = c
    return tasks


print("| beta | task | policy | fine-tuning | start | dip | 10,000 steps | gain (seeds up) | scripted |")
print("|---|---|---|---|---:|---:|---:|---:|---:|")
exps = []
for a in sys.argv[1:]:
    label, rest = a.split("=", 1)
    d, ft = rest.split(":")
    exps.append((label, ft, read(d + "/tables.md")))
for task in sorted({t for _, _, x in exps for t in x}):
    for pol in ("META", "DR", "RANDOM"):
        for label, ft, x in exps:
            if task not in x or pol not in x[task]["adapt"]:
                continue
            a, m = x[task]["adapt"][pol], x[task]["main"][pol]
            scripted = x[task]["scripted"] if pol == "META" else ""
            print(f"| {label} | {task} | {pol} | {ft} | {a[1]} | {a[3]} | {m[x[task]['end']]} | {a[5]} ({a[6]}) | {scripted} |")
