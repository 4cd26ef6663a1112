#!/usr/bin/env python3
"""MeasureTool's P1_Press.csv (12 points: distances 1h, 1.5h, 2h, 3h from the right wall's
boundary particles, each at z = 0.2667H and +-0.015H) -> CSV in deltasph's units:
t_sqrt_g_over_H, p_P1 (the 1.5h points, mean over the three heights), p_P1_1h, p_P1_2h, p_P1_3h,
all p / (rho0 g H). Usage: p1_from_measuretool.py OUTDIR H g [rho0=1000]"""
import sys
out, H, g = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
rho0 = float(sys.argv[4]) if len(sys.argv) > 4 else 1000.0
rows = []
for line in open(out + "/P1_Press.csv"):
    f = line.strip().split(";")
    if not f or not f[0].strip().isdigit():
        continue
    rows.append([float(x) for x in f[1:14]])
scale, tscale = 1.0 / (rho0 * g * H), (g / H) ** 0.5
print("t_sqrt_g_over_H,p_P1,p_P1_1h,p_P1_2h,p_P1_3h")
for r in rows:
    t, p = r[0], r[1:]
    m = [sum(p[3 * k:3 * k + 3]) / 3 * scale for k in range(4)]
    print(f"{t * tscale:.5f},{m[1]:.5f},{m[0]:.5f},{m[2]:.5f},{m[3]:.5f}")
