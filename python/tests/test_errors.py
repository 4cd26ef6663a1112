"""Bad input: the command line's checks and messages, as exceptions naming the key and what it
allows; nothing written."""

import subprocess

import pytest

import deltasph


def refused(tmp_path, case="dam_break", **keys):
    out = tmp_path / "never"
    with pytest.raises(deltasph.ConfigError) as info:
        deltasph.run(case, out=out, progress=False, **keys)
    assert not out.exists(), "a refused run wrote its directory"
    return info.value


def test_out_of_range_names_the_key_and_its_range(tmp_path):
    e = refused(tmp_path, resolution=-5)
    assert e.key == "resolution"
    assert "[2, 4000]" in e.allowed
    assert "`resolution`" in str(e) and "[2, 4000]" in str(e)
    assert isinstance(e, ValueError)


def test_the_message_is_the_command_lines(cli, tmp_path):
    e = refused(tmp_path, resolution=-5)
    p = subprocess.run(
        [str(cli), "run", "dam_break", "--set", "resolution=-5", "--out", str(tmp_path / "c")],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 1
    assert p.stderr.strip() == f"error: {e}"


def test_unknown_key_lists_the_known_keys(tmp_path):
    e = refused(tmp_path, resolutoin=40)
    assert e.key == "resolutoin"
    assert "resolution" in e.allowed and "snapshot_every" in e.allowed
    assert "did you mean" in str(e).lower() or "resolution" in str(e)


def test_wrong_type_and_choice(tmp_path):
    e = refused(tmp_path, resolution="abc")
    assert e.key == "resolution"
    e = refused(tmp_path, scheme="fast")
    assert e.key == "scheme" and "standard" in e.allowed and "delta" in e.allowed


def test_unknown_case_names_the_cases(tmp_path):
    e = refused(tmp_path, case="dam_brake")
    assert e.key == "case" and "dam_break" in e.allowed


def test_the_checks_before_a_run(tmp_path):
    # an interval shorter than the first time step, too many threads
    e = refused(tmp_path, resolution=8, snapshot_every=1e-9)
    assert e.key == "snapshot_every" and "at least one time step" in e.allowed
    e = refused(tmp_path, resolution=8, threads=100000)
    assert e.key == "threads" and "0 for all cores" in e.allowed


def test_a_case_file_names_its_line(tmp_path):
    f = tmp_path / "drop.toml"
    f.write_text('case = "oscillating_drop"\nR = 1\nresolution = 1\n')
    e = refused(tmp_path, case=str(f))
    assert (e.key, e.line) == ("resolution", 3)


def test_the_simulation_checks_as_the_run(tmp_path):
    with pytest.raises(deltasph.ConfigError) as info:
        deltasph.Simulation.from_case("dam_break", cfl=-1)
    assert info.value.key == "cfl" and "(0, 10]" in info.value.allowed
    with pytest.raises(deltasph.ConfigError):
        deltasph.keys("no_such_case")


def test_keys_and_cases():
    c = deltasph.cases()
    assert "dam_break" in c and "oscillating_drop" in c
    k = deltasph.keys("dam_break")
    assert k["resolution"].default == 40 and "[2, 4000]" in k["resolution"].allowed
    assert k["snapshot_every"].default is None and k["snapshot_every"].default_toml == "unset"
    # every case's defaults are values, the tank's too (its CFL and 2D gravity)
    for case in list(c) + ["tank"]:
        for name, key in deltasph.keys(case).items():
            assert key.default is not None or key.default_toml == "unset", (case, name)
    t = deltasph.keys("tank")
    assert t["cfl"].default == 2.0 and "symplectic" in t["cfl"].allowed
    assert t["gravity"].default == [0.0, -1.0]
    cfg = deltasph.config("dam_break", resolution=8)
    assert cfg["resolution"] == 8 and cfg["case"] == "dam_break"
