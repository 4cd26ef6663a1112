#!/usr/bin/env python3
"""P1 numbers as deltasph's `validate` computes them (src/validate.rs, dam_wall): first arrival
(first t with p > 0.05), first peak (max of p over [arrival, arrival + 1]), mean of p over
t in [3.5, 5.5] (trapezoidal, t = t*sqrt(g/H), p in rho0 g H); also the first peak of the
running median over +-0.05 (as validate's plots smooth the impact spikes), less sampling-bound.
Usage: p1_stats.py CSV [COLUMN ...]   (CSV has t_sqrt_g_over_H or t as its first column)"""
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
head, data = rows[0], [[float(x) for x in r] for r in rows[1:] if r]
cols = sys.argv[2:] or [c for c in head[1:] if c.startswith("p_P1")]
t = [r[0] for r in data]
for c in cols:
    p = [r[head.index(c)] for r in data]
    arr = next((ti for ti, pi in zip(t, p) if pi > 0.05), float("nan"))
    peak = max((pi for ti, pi in zip(t, p) if arr <= ti <= arr + 1.0), default=float("nan"))
    med = []
    for ti in t:
        w = sorted(pi for tj, pi in zip(t, p) if abs(tj - ti) <= 0.05)
        med.append(w[len(w) // 2] if len(w) % 2 else 0.5 * (w[len(w) // 2 - 1] + w[len(w) // 2]))
    mpeak = max((m for ti, m in zip(t, med) if arr <= ti <= arr + 1.0), default=float("nan"))
    num = den = 0.0
    for k in range(1, len(t)):
        a, b = max(t[k - 1], 3.5), min(t[k], 5.5)
        if b > a:
            # linear interpolation of p on [t[k-1], t[k]] integrated over [a, b]
            f = lambda x: p[k - 1] + (p[k] - p[k - 1]) * (x - t[k - 1]) / (t[k] - t[k - 1])
            num += 0.5 * (f(a) + f(b)) * (b - a); den += b - a
    print(f"{sys.argv[1]} {c}: arrival={arr:.3f} first_peak={peak:.3f} first_peak_median0.05={mpeak:.3f} mean[3.5,5.5]={num/den:.3f} samples={len(t)}")
