"""deltasph.Simulation: step by step, the states and the energy rows of the run."""

import numpy as np
import pytest

import deltasph
from conftest import DAM, run_cli


def test_energy_at_each_row_equals_the_runs(cli, tmp_path):
    d = tmp_path / "dam"
    run_cli(cli, "dam_break", d, DAM)
    rows = deltasph.read_csv(d / "energy.csv")
    sim = deltasph.Simulation.from_case("dam_break", **DAM)
    assert (sim.t, sim.step_count, sim.dimension) == (0.0, 0, 2)
    names = list(rows)
    for k, step in enumerate(rows["step"]):
        # (the run's steps land on the snapshots' times: the simulation's too)
        taken = sim.step(int(step) - sim.step_count)
        assert sim.step_count == step, taken
        e = sim.energy()
        assert list(e) == names
        assert [e[c] for c in names] == [rows[c][k] for c in names], f"row {k} (step {step})"
    assert sim.done and sim.t == 1.5
    assert sim.step(5) == 0  # at t_end: no more steps

    # the final state is the last snapshot's, particle for particle
    s = deltasph.open(d).snapshot(-1)
    assert sim.n_particles == len(s)
    a, b = np.argsort(sim.id), np.argsort(s.id)
    assert np.array_equal(sim.positions[a], s.positions[b])
    assert np.array_equal(sim.velocity[a], s.velocity[b])
    assert np.array_equal(sim.density[a], s.density[b])
    assert np.array_equal(sim.pressure[a], s.pressure[b])
    assert np.array_equal(sim.mass[a], s.mass[b])


def test_views_are_read_only_and_shaped():
    sim = deltasph.Simulation.from_case("oscillating_drop", resolution=8, threads=1)
    sim.step(3)
    n = sim.n_particles
    assert sim.positions.shape == (n, 2) and sim.density.shape == (n,)
    for a in (sim.positions, sim.velocity, sim.density, sim.pressure, sim.mass, sim.id):
        with pytest.raises(ValueError):
            a[0] = 0
    assert sim.dt > 0 and sim.t > 0 and sim.step_count == 3
    assert "oscillating_drop" in repr(sim) and sim.case == "oscillating_drop"
    assert deltasph.config("oscillating_drop", resolution=8, threads=1)["resolution"] == 8


def test_a_diverging_simulation_raises():
    sim = deltasph.Simulation.from_case("oscillating_drop", resolution=16, dt=0.05, threads=1)
    with pytest.raises(deltasph.DivergedError):
        sim.step(1000)
