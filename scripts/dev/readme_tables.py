#!/usr/bin/env python3
"""README tables 1 and 2 from `selfview evaluate ... --mode images --json OUT` (mm, 3 decimals).

usage: scripts/dev/readme_tables.py OUT.json
"""
import json
import sys

ROWS = ["3P-U", "4P-U", "5P-U", "4P-R", "5P-R", "4P-E", "4P-I", "5P-I", "6P-I", "4P-F", "6P-F"]


def f3(v):
    return " ".join(f"{x:.3f}" for x in v)


def f2(v):
    return " ".join(f"{x:.2f}" for x in v)


d = json.load(open(sys.argv[1]))
for c in d["cases"]:
    disp = " ".join(f"{x:.2f}" for x in c["tcp_displacement_mm"])
    u, v = c["corner_noise"]["sigma_uv_px"]
    print(f"**{c['name']}** ({c['trials']} trials, TCP displaced [{disp}] mm; corner noise measured (u, v) {u:.3f}, {v:.3f} px)\n")
    print("| method | ours mean (x y z) | paper mean | ours max | paper max | vs paper's reference: mean / max | target |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in ROWS:
        m, p, a = c["methods"][r], c["paper"].get(r), c["against_paper_reference"][r]
        ours = r in c["paper"]
        name = r if ours else f"{r} (ours)"
        target = ("met" if all(x["met"] for x in c["targets"]["cells"][r]) else "NOT met") if ours else ""
        print(f"| {name} | {f3(m['mean_mm'])} | {f2(p['mean_mm']) if p else ''} | {f3(m['max_mm'])} | "
              f"{f2(p['max_mm']) if p else ''} | {f3(a['mean_mm'])} / {f3(a['max_mm'])} | {target} |")
    crlb = "; ".join(f"{k} [{f3(v)}]" for k, v in c["crlb_mm"].items())
    print(f"\nCRLB (std, mm) for the measured noise: {crlb}; all targets met: {c['targets']['all_met']}\n")
