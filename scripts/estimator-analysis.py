#!/usr/bin/env python3
"""Reads what scripts/estimator-figures.sh wrote (scripts/results/estimator/) and prints the
figures the README and the estimator issue quote: the light-guide booth's seed-to-seed
difference and its estimate's jumps, the halting times against the time the true error first
met the target, and the estimate's calibration on the Cornell box. Needs numpy and the
OpenEXR bindings (the peers' virtual environment: ../shared/peers/README.md).

    ~/.cache/imphoton-peers-venv/bin/python scripts/estimator-analysis.py
"""
import csv
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "estimator")
sys.path.insert(0, os.path.join(HERE, "..", "..", "shared", "peers"))
import exrio  # noqa: E402

LUM = np.array([0.2126, 0.7152, 0.0722])


def rows(path):
    with open(path) as f:
        return [r for r in csv.DictReader(f)]


def booth():
    a = exrio.read_exr(os.path.join(OUT, "booth-seed1.exr")) @ LUM
    b = exrio.read_exr(os.path.join(OUT, "booth-seed2.exr")) @ LUM
    m = 0.5 * (a + b)
    eps = (0.01 * m.mean()) ** 2
    rel = np.sqrt(((a - b) ** 2 / (m ** 2 + eps)).mean())
    lit = m > 0.05 * m.mean()
    differ = (np.abs(a - b) / np.maximum(m, 1e-30) > 0.5) & lit
    print("booth, 60 s seeds 1 and 2: luminance relRMSE between them %.2f %%, / sqrt 2 = %.2f %%;"
          " %d of %d lit pixels differ by more than 50 %%"
          % (100 * rel, 100 * rel / np.sqrt(2), differ.sum(), lit.sum()))
    for s in (1, 2):
        est = [(float(r["seconds"]), float(r["estimated_error"])) for r in
               rows(os.path.join(OUT, "booth-seed%d.csv" % s)) if r["estimated_error"] not in ("", "inf")]
        jumps, worst = 0, 0.0
        for i, (t, e) in enumerate(est):
            past = [x for _, x in est[:i]]
            if len(past) >= 5:
                med = float(np.median(past))
                worst = max(worst, e / med)
                jumps += e > 2 * med
        print("  seed %d: estimate above twice its running median at %d of %d merges (worst %.2f×)"
              % (s, jumps, len(est), worst))


def halting():
    for s in (1, 2, 3):
        r = rows(os.path.join(OUT, "halting-seed%d.csv" % s))
        stop = float(r[-1]["seconds"])
        met = next((float(x["seconds"]) for x in r if x["true_error"] and float(x["true_error"]) <= 0.05), None)
        final = float(r[-1]["true_error"]) if r[-1]["true_error"] else float("nan")
        print("halting, --target-error 0.05, seed %d: stopped at %.1f s (true error %.2f %%);"
              " the true error first met 5 %% at %s → %s"
              % (s, stop, 100 * final, "%.1f s" % met if met else "never",
                 "%.2f×" % (stop / met) if met else "–"))


def calibration():
    for name in ("imphoton", "imphoton-seed", "path"):
        p = os.path.join(OUT, "cornell", name + ".csv")
        if not os.path.exists(p):
            continue
        r = [x for x in rows(p) if x["true_error"]]
        pts = []
        for t in (10, 30, 60, 120, 300, 600, 1200):
            near = min(r, key=lambda x: abs(float(x["seconds"]) - t))
            if abs(float(near["seconds"]) - t) < 2:
                pts.append("%d s %.2f" % (t, float(near["estimated_error"]) / float(near["true_error"])))
        print("calibration (estimated / true), Cornell, %s: %s" % (name, ", ".join(pts)))


if __name__ == "__main__":
    for part in (booth, halting, calibration):
        try:
            part()
        except FileNotFoundError as e:
            print("(%s: %s missing)" % (part.__name__, e.filename))
