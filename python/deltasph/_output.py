"""Reading a run directory (docs/user-guide.md, "Outputs (contract)") into NumPy arrays.

The tables (energy.csv, probes.csv, wall_forces.csv) are CSV with a header line; the snapshots
(particles/NNNNNN.vtu, indexed by particles.pvd) are VTK XML files with one raw appended block
of little-endian arrays, each preceded by its byte count as a UInt64 (src/io/vtk.rs): a
snapshot's arrays are NumPy views of the file's bytes, without copies.
"""

from __future__ import annotations

import html
import io
import json
import os
import re
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Union

import numpy as np

from . import _deltasph
from ._errors import OutputError

PathLike = Union[str, "os.PathLike[str]"]

_VTK_TYPES = {
    "Float64": "<f8",
    "Float32": "<f4",
    "Int64": "<i8",
    "Int32": "<i4",
    "UInt64": "<u8",
    "UInt32": "<u4",
    "UInt8": "u1",
    "Int8": "i1",
}

_ATTR = re.compile(r'([A-Za-z_][\w.-]*)="([^"]*)"')


def _pandas():
    try:
        import pandas
    except ImportError:
        return None
    return pandas


def read_csv(path: PathLike) -> Dict[str, np.ndarray]:
    """A table of a run (energy.csv, probes.csv, wall_forces.csv, …) as a dict of NumPy arrays
    by column, in the header's order (float64; the ``step`` column int64). Every value is the
    file's to the bit (they are written in shortest round-trip form). A malformed line is an
    :class:`OutputError` naming the file and the line."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as e:
        raise OutputError(f"cannot read {path}: {e.strerror or e}", str(path)) from None
    lines = text.split(b"\n")
    header = lines[0].decode("utf-8", "replace").strip()
    if not header:
        raise OutputError(f"{path}:1: no header line", str(path), 1)
    names = header.split(",")
    rows = lines[1:]
    while rows and not rows[-1].strip():
        rows.pop()
    data = None
    if rows:
        try:
            # (NumPy's parser rounds correctly: the values are the file's to the bit)
            data = np.loadtxt(io.BytesIO(b"\n".join(rows)), delimiter=",", ndmin=2, dtype=np.float64)
        except ValueError:
            data = None
        if data is not None and data.shape != (len(rows), len(names)):
            data = None
    if data is None:
        data = _parse_rows(path, names, rows)
    columns = np.ascontiguousarray(data.T)
    out: Dict[str, np.ndarray] = {}
    for name, col in zip(names, columns):
        out[name] = col.astype(np.int64) if name == "step" else col
    return out


def _parse_rows(path: Path, names: List[str], rows: List[bytes]) -> np.ndarray:
    """The rows one by one: the error names the first bad line."""
    data = np.empty((len(rows), len(names)), dtype=np.float64)
    for k, ln in enumerate(rows):
        fields = ln.split(b",")
        if len(fields) != len(names):
            raise OutputError(
                f"{path}:{k + 2}: {len(fields)} values, the header has {len(names)} columns"
                + (" (the run may be writing this line now)" if k == len(rows) - 1 else ""),
                str(path),
                k + 2,
            )
        try:
            data[k] = [float(x) for x in fields]
        except ValueError:
            bad = next(x for x in fields if not _is_float(x))
            raise OutputError(
                f"{path}:{k + 2}: {bad.decode('utf-8', 'replace')!r} is not a number",
                str(path),
                k + 2,
            ) from None
    return data


def _is_float(x: bytes) -> bool:
    try:
        float(x)
    except ValueError:
        return False
    return True


class Snapshot:
    """One particle snapshot (a ``.vtu``, or a ``.pvtu`` of pieces): the time ``t`` and the
    particle fields as NumPy arrays (read-only views of the file's bytes; a snapshot in pieces
    is joined into one copy).

    ``positions`` and ``velocity`` have shape (N, dimension); ``density``, ``pressure``,
    ``mass``, ``smoothing_length``, ``diffusive_power``, ``viscous_power`` and ``id`` shape
    (N,). ``fields`` holds every point array as the file names it (``Points`` and
    ``velocity`` with 3 components, z = 0 in 2D); ``snapshot["density"]`` reads one.
    """

    def __init__(self, path: Path, t: float, fields: Dict[str, np.ndarray], dimension: int):
        self.path = path
        self.t = t
        self.fields = fields
        self.dimension = dimension

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f"{name!r}: {self.path} has {sorted(self.fields)}") from None

    @property
    def positions(self) -> np.ndarray:
        return self["Points"][:, : self.dimension]

    @property
    def velocity(self) -> np.ndarray:
        return self["velocity"][:, : self.dimension]

    @property
    def density(self) -> np.ndarray:
        return self["density"]

    @property
    def pressure(self) -> np.ndarray:
        return self["pressure"]

    @property
    def mass(self) -> np.ndarray:
        return self["mass"]

    @property
    def smoothing_length(self) -> np.ndarray:
        return self["smoothing_length"]

    @property
    def diffusive_power(self) -> np.ndarray:
        return self["diffusive_power"]

    @property
    def viscous_power(self) -> np.ndarray:
        return self["viscous_power"]

    @property
    def id(self) -> np.ndarray:
        return self["id"]

    def __len__(self) -> int:
        return int(self["Points"].shape[0])

    def __repr__(self) -> str:
        return f"Snapshot(t={self.t!r}, particles={len(self)}, path={str(self.path)!r})"


def _vtu_arrays(path: Path) -> tuple:
    """The arrays of one .vtu (name → array, as views of the file's bytes) and its TIME."""
    try:
        data = path.read_bytes()
    except OSError as e:
        raise OutputError(f"cannot read {path}: {e.strerror or e}", str(path)) from None
    marker = data.find(b'<AppendedData encoding="raw">')
    if marker < 0:
        raise OutputError(f"{path}: no raw appended data (not a deltasph snapshot)", str(path))
    base = data.find(b"_", marker) + 1
    head = data[:marker].decode("utf-8", "replace")
    vtk = re.search(r"<VTKFile ([^>]*)>", head)
    attrs = dict(_ATTR.findall(vtk.group(1))) if vtk else {}
    if attrs.get("header_type", "UInt32") != "UInt64" or attrs.get("byte_order") != "LittleEndian":
        raise OutputError(
            f"{path}: header_type {attrs.get('header_type')!r}, byte_order "
            f"{attrs.get('byte_order')!r}: deltasph writes UInt64, LittleEndian",
            str(path),
        )
    arrays: Dict[str, np.ndarray] = {}
    time = None
    for m in re.finditer(r"<DataArray ([^>]*?)/?>", head):
        a = dict(_ATTR.findall(m.group(1)))
        name = html.unescape(a.get("Name", ""))
        ty = _VTK_TYPES.get(a.get("type", ""))
        if ty is None or a.get("format") != "appended":
            raise OutputError(f"{path}: array {name!r} of type {a.get('type')!r}, format {a.get('format')!r}", str(path))
        at = base + int(a["offset"])
        if at + 8 > len(data):
            raise OutputError(f"{path}: array {name!r} lies past the end of the file (truncated?)", str(path))
        nbytes = int.from_bytes(data[at : at + 8], "little")
        dtype = np.dtype(ty)
        if at + 8 + nbytes > len(data) or nbytes % dtype.itemsize:
            raise OutputError(f"{path}: array {name!r} of {nbytes} bytes does not fit the file (truncated?)", str(path))
        arr = np.frombuffer(data, dtype=dtype, count=nbytes // dtype.itemsize, offset=at + 8)
        comps = int(a.get("NumberOfComponents", "1"))
        if comps > 1:
            arr = arr.reshape(-1, comps)
        if name == "TIME":
            time = float(arr[0])
        else:
            arrays[name] = arr
    if "Points" not in arrays:
        raise OutputError(f"{path}: no Points array", str(path))
    return arrays, time


def read_vtu(path: PathLike, dimension: int = 3) -> Snapshot:
    """A snapshot file (``.vtu``, or the ``.pvtu`` index of a distributed run's pieces) as a
    :class:`Snapshot`; ``dimension`` cuts the positions and velocities to 2 components in 2D."""
    path = Path(path)
    if path.suffix == ".pvtu":
        try:
            text = path.read_text()
        except OSError as e:
            raise OutputError(f"cannot read {path}: {e.strerror or e}", str(path)) from None
        pieces = [html.unescape(s) for s in re.findall(r'<Piece Source="([^"]*)"', text)]
        if not pieces:
            raise OutputError(f"{path}: no pieces", str(path))
        parts = [_vtu_arrays(path.parent / p) for p in pieces]
        names = parts[0][0].keys()
        fields = {n: np.concatenate([p[0][n] for p in parts]) for n in names}
        for f in fields.values():
            f.flags.writeable = False
        return Snapshot(path, parts[0][1], fields, dimension)
    fields, time = _vtu_arrays(path)
    return Snapshot(path, time, fields, dimension)


def _table_or_frame(table: Dict[str, np.ndarray], pandas: Optional[bool]) -> Any:
    if pandas is False:
        return table
    pd = _pandas()
    if pd is None:
        if pandas:
            raise ImportError("pandas=True, but pandas is not installed (pip install pandas)")
        return table
    return pd.DataFrame(table)


class Run:
    """A run directory (``deltasph.open(path)``): its tables, summary, configuration and
    snapshots. Every attribute reads the file when it changed (a run that goes on in another
    process shows its latest rows)."""

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise OutputError(f"{self.path}: not a directory", str(self.path))
        if not any((self.path / f).exists() for f in ("summary.json", "energy.csv", "checkpoint.bin")):
            raise OutputError(
                f"{self.path}: not a run directory (no summary.json, energy.csv or checkpoint.bin)",
                str(self.path),
            )
        self._cache: Dict[str, tuple] = {}

    # --- files, read when they changed

    def _read(self, name: str, reader, key: Optional[str] = None):
        p = self.path / name
        try:
            st = p.stat()
        except OSError:
            raise OutputError(f"{p}: no such file", str(p)) from None
        stamp = (st.st_mtime_ns, st.st_size)
        key = key or name
        hit = self._cache.get(key)
        if hit is not None and hit[0] == stamp:
            return hit[1]
        value = reader(p)
        self._cache[key] = (stamp, value)
        return value

    def table(self, name: str, pandas: Optional[bool] = None) -> Any:
        """The table ``name`` (``"energy"``, ``"probes"``, ``"wall_forces"`` or a file name) as a
        dict of NumPy arrays by column, or a pandas DataFrame (``pandas=None``: when pandas is
        installed; True: always; False: never)."""
        file = name if name.endswith(".csv") else f"{name}.csv"
        return _table_or_frame(self._read(file, read_csv), pandas)

    @property
    def energy(self) -> Any:
        """energy.csv: ``t, step, dt, E_k, E_p, E_c, E_m``, the heats, ``E_tot``, the powers."""
        return self.table("energy")

    @property
    def probes(self) -> Any:
        """probes.csv: the case's probes (docs/user-guide.md, the cases' tables)."""
        return self.table("probes")

    @property
    def wall_forces(self) -> Any:
        """wall_forces.csv (cases with walls), or None when the run has none."""
        if not (self.path / "wall_forces.csv").exists():
            return None
        return self.table("wall_forces")

    @property
    def summary(self) -> Dict[str, Any]:
        """summary.json (written last, atomically): ``status``, ``steps``, ``t``, the headline
        numbers, …"""

        def load(p: Path):
            try:
                return json.loads(p.read_text())
            except json.JSONDecodeError as e:
                raise OutputError(f"{p}:{e.lineno}: {e.msg}", str(p), e.lineno) from None

        return self._read("summary.json", load)

    @property
    def status(self) -> str:
        """``completed``, ``suspect``, ``diverged``, ``interrupted``, or ``running`` when there is
        no summary yet (a run under way, or killed: ``resume()`` continues it)."""
        if not (self.path / "summary.json").exists():
            return "running"
        return self.summary["status"]

    @property
    def config(self) -> Dict[str, Any]:
        """config.toml, the resolved configuration (runnable again), as a dict."""
        return self._read("config.toml", lambda p: _deltasph.parse_toml(p.read_text(), str(p)))

    @property
    def case(self) -> str:
        """The case's name."""
        return self.config["case"]

    @property
    def dimension(self) -> int:
        """2 or 3 (from config.toml; 3 without it: the snapshots' 3 components)."""
        if not (self.path / "config.toml").exists():
            return 3
        described = self._read(
            "config.toml", lambda p: _deltasph.describe_config(p.read_text()), key="described"
        )
        return described[1]

    def _pvd(self) -> List[tuple]:
        def load(p: Path):
            text = p.read_text()
            return [
                (float(t), html.unescape(f))
                for t, f in re.findall(r'<DataSet timestep="([^"]*)"[^>]*file="([^"]*)"', text)
            ]

        if not (self.path / "particles.pvd").exists():
            return []
        return self._read("particles.pvd", load)

    @property
    def snapshots(self) -> np.ndarray:
        """The times of the snapshots (``snapshot_every``; empty without), in order."""
        return np.array([t for t, _ in self._pvd()], dtype=np.float64)

    @property
    def snapshot_files(self) -> List[Path]:
        return [self.path / f for _, f in self._pvd()]

    def snapshot(self, i: int = -1) -> Snapshot:
        """Snapshot ``i`` (negative: from the end) as a :class:`Snapshot`."""
        entries = self._pvd()
        if not entries:
            raise OutputError(
                f"{self.path}: no snapshots (run with snapshot_every=… to write them)", str(self.path)
            )
        try:
            t, f = entries[i]
        except IndexError:
            raise IndexError(f"snapshot {i}: the run has {len(entries)} (0 to {len(entries) - 1})") from None
        return read_vtu(self.path / f, self.dimension)

    def iter_snapshots(self) -> Iterator[Snapshot]:
        for k in range(len(self._pvd())):
            yield self.snapshot(k)

    @property
    def log(self) -> str:
        """run.log: the header, progress lines, warnings and the last line."""
        p = self.path / "run.log"
        return p.read_text() if p.exists() else ""

    @property
    def figures(self) -> List[Path]:
        return sorted((self.path / "figures").glob("*.png"))

    def resume(
        self,
        t_end: Optional[float] = None,
        periods: Optional[float] = None,
        threads: Optional[int] = None,
        progress: Any = True,
    ) -> "Run":
        """Continue the run from its checkpoint (``deltasph resume DIR``), to its t_end or a
        later ``t_end``/``periods``; the outputs continue as if it had never stopped. Returns
        this run."""
        from ._run import resume

        resume(self.path, t_end=t_end, periods=periods, threads=threads, progress=progress)
        return self

    def __repr__(self) -> str:
        try:
            s = self.summary
            what = f"{s['case']}, {s['status']}, t = {s['t']:.6g}, {s['steps']} steps"
        except Exception:
            what = self.status
        return f"Run({str(self.path)!r}: {what})"


def open(path: PathLike) -> Run:  # noqa: A001 (deltasph.open shadows the builtin on purpose)
    """The run directory ``path`` (written by ``deltasph run``, ``deltasph.run`` or a study)."""
    return Run(path)
