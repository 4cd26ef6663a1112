"""deltasph.run against the command line: the same files with the same bits."""

import json

import deltasph
from conftest import DAM, run_cli

# the numbers of summary.json that measure the machine, not the run
TIMINGS = {"wall_s", "particle_steps_per_s", "pair_interactions_per_s"}


def files_of(d):
    return sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file())


def test_run_writes_the_files_of_the_cli_bit_for_bit(cli, tmp_path):
    a, b = tmp_path / "cli", tmp_path / "py"
    run_cli(cli, "dam_break", a, DAM)
    r = deltasph.run("dam_break", out=b, progress=False, **DAM)
    assert r.status == "completed"
    assert files_of(a) == files_of(b)
    # every table, snapshot, index, configuration and figure is the same bytes; the
    # checkpoint, the log and the summary carry wall-clock seconds
    timed = {"checkpoint.bin", "run.log", "summary.json"}
    same = [f for f in files_of(a) if f not in timed]
    for f in ["energy.csv", "probes.csv", "wall_forces.csv", "config.toml", "particles.pvd"]:
        assert f in same
    assert sum(f.startswith("particles/") for f in same) == 4
    for f in same:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert {k: v for k, v in sa.items() if k not in TIMINGS} == {
        k: v for k, v in sb.items() if k not in TIMINGS
    }


def test_force_replaces_a_run_and_a_second_run_is_refused(tmp_path):
    d = tmp_path / "r"
    deltasph.run("dam_break", out=d, progress=False, **DAM)
    try:
        deltasph.run("dam_break", out=d, progress=False, **DAM)
    except deltasph.RunError as e:
        assert "--force" in str(e) and e.path == str(d)
    else:
        raise AssertionError("a second run into the same directory was not refused")
    r = deltasph.run("dam_break", out=d, force=True, progress=False, **DAM)
    assert r.status == "completed"


def test_progress_callable_sees_the_run_to_its_end(tmp_path):
    seen = []
    deltasph.run(
        "dam_break",
        out=tmp_path / "r",
        progress=lambda t, t_end, step: seen.append((t, t_end, step)),
        **{**DAM, "resolution": 16},
    )
    assert seen, "the progress callable was never called"
    t, t_end, step = seen[-1]
    assert (t, t_end) == (1.5, 1.5) and step > 0


def test_a_diverging_run_raises_diverged_error_with_its_summary(tmp_path):
    d = tmp_path / "bad"
    try:
        deltasph.run("oscillating_drop", out=d, progress=False, resolution=16, dt=0.05, threads=1)
    except deltasph.DivergedError as e:
        assert e.run.status == "diverged"
        assert e.run.summary["message"] in str(e) or "step" in str(e)
    else:
        raise AssertionError("the diverging run did not raise")
