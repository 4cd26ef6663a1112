"""A tour of the Python package (docs/python.md): run a case, read its budget, probes and
snapshots, step a simulation, and plot them with matplotlib.

    pip install ./python matplotlib
    python docs/python_tutorial.py          # ~10 s on 2 cores; writes runs/ and tutorial_*.png

The case is the dam break against a wall (docs/user-guide.md, "Walls and gravity"; Zhou et al.
1999): a water column 2H × H released in a tank 5.366H long, whose pressure at the sensor P1
on the far wall is probes.csv's `p_P1`. The energy budget is docs/physics.md §5: E_tot =
E_k + E_p + E_c + Q_δ + Q_ν + Q_s + Q̂_s is constant up to time-integration error.
"""

import matplotlib

matplotlib.use("Agg")  # files, no window
import matplotlib.pyplot as plt
import numpy as np

import deltasph

# 1. what the case takes
for key, k in deltasph.keys("dam_break_wall").items():
    if key in ("resolution", "t_end", "snapshot_every"):
        print(f"{key:16} default {k.default_toml:8} {k.allowed}")

# 2. a run: the files of `deltasph run dam_break_wall --set …`, with a progress bar
run = deltasph.run(
    "dam_break_wall", out="runs/wall", resolution=20, t_end=6, snapshot_every=1.0, threads=2, force=True
)
s = run.summary
print(f"{s['status']}: {s['particles']} particles, {s['steps']} steps in {s['wall_s']:.1f} s")
print(f"(E_tot − E_tot0)/E_m0 = {s['e_tot_drift_over_e_m0']:.2e}")

# 3. the energy budget: every term against time, over E_m0
e = run.table("energy", pandas=False)  # a dict of NumPy arrays (run.energy: a DataFrame with pandas)
t, em0 = e["t"], s["e_m0"]
fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
for name in ["E_k", "E_p", "E_c", "Q_delta", "Q_s", "Q_s_hat"]:
    a.plot(t, (e[name] - e[name][0]) / em0, label=name)
a.plot(t, (e["E_tot"] - e["E_tot"][0]) / em0, "k", lw=2, label="E_tot")
a.set(xlabel="t / √(H/g)", ylabel="change / E_m0", title="energy budget")
a.legend(ncol=2, fontsize=8)
b.semilogy(t[1:], np.abs(e["E_tot"][1:] - e["E_tot"][0]) / em0)
b.set(xlabel="t / √(H/g)", ylabel="|E_tot − E_tot0| / E_m0", title="the budget closes")
fig.tight_layout()
fig.savefig("tutorial_energy.png", dpi=120)

# 4. the probes: the pressure at P1 and P2 on the wall, and the forces on the walls
p = run.table("probes", pandas=False)
w = run.table("wall_forces", pandas=False)
fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5))
a.plot(p["t"], p["p_P1"], label="P1")
a.plot(p["t"], p["p_P2"], label="P2")
a.set(xlabel="t / √(H/g)", ylabel="p / ρ0gH", title="wall pressure")
a.legend()
for col in [c for c in w if c.endswith("_Fx")]:
    b.plot(w["t"], w[col], label=col)
b.set(xlabel="t / √(H/g)", ylabel="F_x / ρ0gH²", title="wall forces (wall_forces.csv)")
b.legend(fontsize=8)
fig.tight_layout()
fig.savefig("tutorial_probes.png", dpi=120)

# 5. the snapshots: pressure and speed of the particles at each snapshot time
times = run.snapshots
fig, axes = plt.subplots(2, 3, figsize=(14, 6), sharex=True, sharey=True)
for ax, i in zip(axes.flat, range(0, len(times))):
    snap = run.snapshot(i)
    x, y = snap.positions.T
    ax.scatter(x, y, c=np.linalg.norm(snap.velocity, axis=1), s=1, cmap="viridis")
    ax.set_title(f"t = {snap.t:g}: |u|")
    ax.set_aspect("equal")
fig.tight_layout()
fig.savefig("tutorial_snapshots.png", dpi=120)

# 6. step by step: the same states as the run, bit for bit (docs/python.md, "Step by step")
sim = deltasph.Simulation.from_case("dam_break_wall", resolution=20, t_end=6, snapshot_every=1.0, threads=2)
sim.step(10)
row = sim.energy()
i = int(np.searchsorted(e["step"], 10))
print(f"step 10: E_tot {row['E_tot']!r} (energy.csv: {float(e['E_tot'][i])!r}), max ρ {sim.density.max():.5f}")

print("wrote tutorial_energy.png, tutorial_probes.png, tutorial_snapshots.png")
