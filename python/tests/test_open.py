"""deltasph.open: the tables, summary, configuration and snapshots of a run directory."""

import re
import struct

import numpy as np
import pytest

import deltasph
from conftest import DAM, run_cli


@pytest.fixture(scope="module")
def dam(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("open") / "dam"
    run_cli(cli, "dam_break", d, DAM)
    return d


def test_energy_and_probes_are_the_files_columns(dam):
    r = deltasph.open(dam)
    e = r.table("energy", pandas=False)
    lines = (dam / "energy.csv").read_text().splitlines()
    assert list(e) == lines[0].split(",")
    assert all(len(v) == len(lines) - 1 for v in e.values())
    # the values to the bit (written in shortest round-trip form)
    last = [float(x) for x in lines[-1].split(",")]
    assert [e[k][-1] for k in e] == last
    assert e["step"].dtype == np.int64 and e["step"][0] == 0
    p = r.table("probes", pandas=False)
    assert list(p) == ["t", "front_x", "column_height_now"]
    w = r.wall_forces
    assert w is not None and "t" in w


def test_summary_and_config(dam):
    r = deltasph.open(dam)
    s = r.summary
    assert s["status"] == r.status == "completed"
    assert s["case"] == r.case == "dam_break"
    assert r.config["resolution"] == 8 and r.config["snapshot_every"] == 0.5
    assert r.dimension == 2
    assert s["steps"] == r.table("energy", pandas=False)["step"][-1]


def vtu_array(path, name):
    """An array of a .vtu decoded here with struct, independently of the package."""
    data = path.read_bytes()
    head = data[: data.index(b"<AppendedData")].decode()
    m = re.search(r'type="Float64" Name="%s" NumberOfComponents="(\d)" format="appended" offset="(\d+)"' % name, head)
    comps, offset = int(m.group(1)), int(m.group(2))
    base = data.index(b"_", data.index(b"<AppendedData")) + 1 + offset
    (nbytes,) = struct.unpack("<Q", data[base : base + 8])
    values = struct.unpack("<%dd" % (nbytes // 8), data[base + 8 : base + 8 + nbytes])
    return np.array(values).reshape(-1, comps) if comps > 1 else np.array(values)


def test_snapshots(dam):
    r = deltasph.open(dam)
    assert list(r.snapshots) == [0.0, 0.5, 1.0, 1.5]
    s = r.snapshot(-1)
    assert s.t == 1.5 and len(s) == r.summary["particles"]
    assert s.positions.shape == (len(s), 2) and s.velocity.shape == (len(s), 2)
    f = dam / "particles" / "000003.vtu"
    for name in ["density", "pressure", "mass", "smoothing_length", "diffusive_power"]:
        assert np.array_equal(s[name], vtu_array(f, name)), name
    assert np.array_equal(s.positions, vtu_array(f, "Points")[:, :2])
    assert np.array_equal(s.velocity, vtu_array(f, "velocity")[:, :2])
    assert sorted(s.id) == list(range(len(s)))
    # the arrays are views of the file's bytes: read-only
    with pytest.raises(ValueError):
        s.density[0] = 0.0
    # the first snapshot is the initial state: at rest, the mass the summary's E_m0 is of
    s0 = r.snapshot(0)
    assert s0.t == 0.0 and not s0.velocity.any()
    with pytest.raises(IndexError):
        r.snapshot(4)


def test_pandas_when_installed(dam):
    pd = pytest.importorskip("pandas")
    e = deltasph.open(dam).energy
    assert isinstance(e, pd.DataFrame) and list(e.columns)[:3] == ["t", "step", "dt"]


def test_clear_errors_name_the_file_and_line(tmp_path, dam):
    with pytest.raises(deltasph.OutputError, match="not a run directory"):
        deltasph.open(tmp_path)
    bad = tmp_path / "energy.csv"
    text = (dam / "energy.csv").read_text().splitlines()
    text[3] = text[3].replace(",", ",x", 1)
    bad.write_text("\n".join(text) + "\n")
    with pytest.raises(deltasph.OutputError) as info:
        deltasph.read_csv(bad)
    assert info.value.line == 4 and f"{bad}:4:" in str(info.value)
    trunc = tmp_path / "t.vtu"
    trunc.write_bytes((dam / "particles" / "000001.vtu").read_bytes()[:-2000])
    with pytest.raises(deltasph.OutputError, match="truncated"):
        deltasph.read_vtu(trunc)
