//! ParaView output: particle snapshots as VTK XML UnstructuredGrid files (`.vtu`) and a time
//! series index as a ParaView collection (`.pvd`), written by hand.
//!
//! A `.vtu` file is an XML header that describes the grid (points, cells, point fields) followed by
//! one `<AppendedData encoding="raw">` block holding every array as raw little-endian bytes. Each
//! particle is one `VTK_VERTEX` cell, so ParaView shows the particles directly (no glyph filter
//! needed) and any point field can be used for colouring.
//!
//! Why raw appended data rather than ASCII or base64 inline arrays: it is the most compact form
//! (8 bytes per `f64`, no text), it is fast to write and to read, and it stores every `f64` bit for
//! bit, so a snapshot is exact (no decimal rounding; `-0.0`, subnormals and extremes survive).
//!
//! Layout of the appended block (`header_type="UInt64"`): after the `_` marker, each array is its
//! byte count as a little-endian `u64` followed by the bytes; a `DataArray`'s `offset` attribute is
//! the position of its byte count, counted from the first byte after `_`.
//!
//! Both files are written atomically: into a temporary file in the same directory, flushed and
//! fsynced, then renamed onto the final name, so a reader never sees a half-written file.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// One per-point field of a snapshot: `components` values per point, point after point.
///
/// `values.len()` must be `components × number of points`. Use `components = 1` for scalars and
/// `components = 3` for vectors (pad 2D vectors with a zero third component, as ParaView expects).
/// Integer fields (particle ids, ...) are passed as `f64`.
#[derive(Clone, Copy, Debug)]
pub struct PointField<'a> {
    /// The array name shown in ParaView (XML-escaped on output).
    pub name: &'a str,
    /// Values per point (1 or 3).
    pub components: usize,
    /// `components × N` values, interleaved per point.
    pub values: &'a [f64],
}

/// Write one particle snapshot to `path` as a VTK XML UnstructuredGrid (`.vtu`) with raw appended
/// little-endian data: `points` as a `Float64` 3-component `Points` array, one `VTK_VERTEX` cell
/// per point, and each of `fields` as a `Float64` point-data array.
///
/// Returns an [`io::ErrorKind::InvalidInput`] error naming the field when a field has zero
/// components or not `components × points.len()` values (nothing is written then), and io errors
/// that name the path for any file-system failure.
pub fn write_vtu(path: &Path, points: &[[f64; 3]], fields: &[PointField]) -> io::Result<()> {
    write_vtu_with(path, points, fields, &VtuExtras::default())
}

/// What a snapshot may carry beyond Float64 point fields.
#[derive(Clone, Copy, Debug, Default)]
pub struct VtuExtras<'a> {
    /// The simulation time, as the `TIME` field data ParaView reads (so a single file, opened
    /// alone, shows its time).
    pub time: Option<f64>,
    /// Integer particle ids, written as an `Int64` point array `id`.
    pub ids: Option<&'a [u32]>,
}

/// The index of a snapshot written in pieces (one .vtu per rank of a distributed run): a
/// `.pvtu` naming the `pieces` (paths relative to it) and the point arrays they hold, the
/// `Float64` `fields` (name, components) and, with `ids`, the `Int64` array `id`.
pub fn write_pvtu(
    path: &Path,
    pieces: &[String],
    fields: &[(&str, usize)],
    ids: bool,
) -> io::Result<()> {
    let mut x = String::from("<?xml version=\"1.0\"?>\n");
    x.push_str(
        "<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n  <PUnstructuredGrid GhostLevel=\"0\">\n    <PPointData>\n",
    );
    for (name, c) in fields {
        x.push_str(&format!(
            "      <PDataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{c}\"/>\n"
        ));
    }
    if ids {
        x.push_str("      <PDataArray type=\"Int64\" Name=\"id\" NumberOfComponents=\"1\"/>\n");
    }
    x.push_str(
        "    </PPointData>\n    <PPoints>\n      <PDataArray type=\"Float64\" Name=\"Points\" \
         NumberOfComponents=\"3\"/>\n    </PPoints>\n",
    );
    for p in pieces {
        x.push_str(&format!("    <Piece Source=\"{p}\"/>\n"));
    }
    x.push_str("  </PUnstructuredGrid>\n</VTKFile>\n");
    crate::io::write_atomic(path, x.as_bytes())
}

/// [`write_vtu`] with the `TIME` field data and integer ids of `extras`.
pub fn write_vtu_with(
    path: &Path,
    points: &[[f64; 3]],
    fields: &[PointField],
    extras: &VtuExtras,
) -> io::Result<()> {
    check_vtu_input(path, points.len(), fields, extras)?;
    let (arrays, point_fields) = vtu_arrays(points.len(), fields, extras);
    let head = vtu_header(&arrays, point_fields, points.len(), extras.time.is_some());
    write_atomic_with(path, |w| {
        w.write_all(head.as_bytes())?;
        write_appended(w, points, fields, extras)?;
        w.write_all(b"\n  </AppendedData>\n</VTKFile>\n")
    })
}

/// An error naming the field (or the ids) whose length does not match the `n` points.
fn check_vtu_input(
    path: &Path,
    n: usize,
    fields: &[PointField],
    extras: &VtuExtras,
) -> io::Result<()> {
    if let Some(ids) = extras.ids
        && ids.len() != n
    {
        return Err(invalid_input(format!(
            "{}: {} ids for {n} points",
            path.display(),
            ids.len()
        )));
    }
    for f in fields {
        if f.components == 0 {
            return Err(invalid_input(format!(
                "{}: point field \"{}\" has 0 components",
                path.display(),
                f.name
            )));
        }
        if f.components.checked_mul(n) != Some(f.values.len()) {
            return Err(invalid_input(format!(
                "{}: point field \"{}\" has {} values, expected {} components × {} points",
                path.display(),
                f.name,
                f.values.len(),
                f.components,
                n
            )));
        }
    }
    Ok(())
}

/// One array of a `.vtu`, as its header names it and the appended block holds it.
struct VtuArray<'b> {
    name: &'b str,
    ty: &'static str,
    components: usize,
    /// Its bytes in the appended block (after its byte count).
    bytes: u64,
    /// The position of its byte count in the appended block.
    offset: u64,
}

/// The arrays of a snapshot of `n` points, in the order they appear in the header and in the
/// appended block: the point fields (and `id`), `Points`, the cells' `connectivity`, `offsets`
/// and `types`, and `TIME`; with the number of point-data arrays.
fn vtu_arrays<'b>(
    n: usize,
    fields: &[PointField<'b>],
    extras: &VtuExtras,
) -> (Vec<VtuArray<'b>>, usize) {
    let n64 = n as u64;
    let array = |name, ty, components, bytes| VtuArray {
        name,
        ty,
        components,
        bytes,
        offset: 0,
    };
    let mut arrays: Vec<VtuArray> = fields
        .iter()
        .map(|f| array(f.name, "Float64", f.components, f.values.len() as u64 * 8))
        .collect();
    if extras.ids.is_some() {
        arrays.push(array("id", "Int64", 1, n64 * 8));
    }
    let point_fields = arrays.len();
    arrays.push(array("Points", "Float64", 3, n64 * 24));
    for (name, ty, size) in [
        ("connectivity", "Int64", 8),
        ("offsets", "Int64", 8),
        ("types", "UInt8", 1),
    ] {
        arrays.push(array(name, ty, 1, n64 * size));
    }
    if extras.time.is_some() {
        arrays.push(array("TIME", "Float64", 1, 8));
    }
    let mut offset = 0u64;
    for a in &mut arrays {
        a.offset = offset;
        offset += 8 + a.bytes;
    }
    (arrays, point_fields)
}

/// The XML of a `.vtu` up to the `_` that opens its appended block: `TIME` (the last array,
/// `time`: if any) as field data, the first `point_fields` arrays as point data, then the points
/// and the cells.
fn vtu_header(arrays: &[VtuArray], point_fields: usize, n: usize, time: bool) -> String {
    let data_array = |out: &mut String, a: &VtuArray, indent: &str| {
        let _ = writeln!(
            out,
            "{indent}<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"appended\" offset=\"{}\"/>",
            a.ty,
            xml_escape(a.name),
            a.components,
            a.offset
        );
    };
    let nf = point_fields;
    let mut head = String::with_capacity(1024 + 160 * arrays.len());
    head.push_str("<?xml version=\"1.0\"?>\n");
    head.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    );
    head.push_str("  <UnstructuredGrid>\n");
    if time {
        let k = arrays.len() - 1;
        head.push_str("    <FieldData>\n");
        let _ = writeln!(
            head,
            "      <DataArray type=\"Float64\" Name=\"TIME\" NumberOfTuples=\"1\" format=\"appended\" offset=\"{}\"/>",
            arrays[k].offset
        );
        head.push_str("    </FieldData>\n");
    }
    let _ = writeln!(
        head,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
    );
    head.push_str("      <PointData>\n");
    for a in &arrays[..nf] {
        data_array(&mut head, a, "        ");
    }
    head.push_str("      </PointData>\n");
    head.push_str("      <Points>\n");
    data_array(&mut head, &arrays[nf], "        ");
    head.push_str("      </Points>\n");
    head.push_str("      <Cells>\n");
    for a in &arrays[nf + 1..nf + 4] {
        data_array(&mut head, a, "        ");
    }
    head.push_str("      </Cells>\n");
    head.push_str("    </Piece>\n");
    head.push_str("  </UnstructuredGrid>\n");
    head.push_str("  <AppendedData encoding=\"raw\">\n_");
    head
}

/// The appended block's arrays, each its byte count then its little-endian bytes, in the order
/// of [`vtu_arrays`].
fn write_appended(
    w: &mut impl Write,
    points: &[[f64; 3]],
    fields: &[PointField],
    extras: &VtuExtras,
) -> io::Result<()> {
    let (n, n64) = (points.len(), points.len() as u64);
    for f in fields {
        w.write_all(&(f.values.len() as u64 * 8).to_le_bytes())?;
        for v in f.values {
            w.write_all(&v.to_le_bytes())?;
        }
    }
    if let Some(ids) = extras.ids {
        w.write_all(&(n64 * 8).to_le_bytes())?;
        for &i in ids {
            w.write_all(&(i as i64).to_le_bytes())?;
        }
    }
    w.write_all(&(n64 * 24).to_le_bytes())?;
    for p in points {
        for v in p {
            w.write_all(&v.to_le_bytes())?;
        }
    }
    w.write_all(&(n64 * 8).to_le_bytes())?;
    for i in 0..n64 {
        w.write_all(&(i as i64).to_le_bytes())?;
    }
    w.write_all(&(n64 * 8).to_le_bytes())?;
    for i in 1..=n64 {
        w.write_all(&(i as i64).to_le_bytes())?;
    }
    w.write_all(&n64.to_le_bytes())?;
    const VTK_VERTEX: u8 = 1;
    for _ in 0..n {
        w.write_all(&[VTK_VERTEX])?;
    }
    if let Some(t) = extras.time {
        w.write_all(&8u64.to_le_bytes())?;
        w.write_all(&t.to_le_bytes())?;
    }
    Ok(())
}

/// A ParaView collection (`.pvd`): the index of a time series of snapshot files, so ParaView
/// opens the whole run as one animated data set.
#[derive(Clone, Debug, Default)]
pub struct PvdCollection {
    entries: Vec<(f64, String)>,
}

impl PvdCollection {
    /// An empty collection.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a snapshot at simulation time `time`; `file` is its name relative to the `.pvd` file's
    /// directory, with `/` separators (e.g. `particles/000000.vtu`).
    pub fn push(&mut self, time: f64, file: String) {
        self.entries.push((time, file));
    }

    /// Number of snapshots.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there are no snapshots.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The (time, relative file name) entries, in push order.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Write the collection to `path` atomically (temporary file + rename). Times are written in
    /// shortest round-trip form, so they parse back to the same `f64`. A non-finite time is an
    /// [`io::ErrorKind::InvalidInput`] error (nothing is written then).
    pub fn write(&self, path: &Path) -> io::Result<()> {
        let mut s = String::with_capacity(160 + 96 * self.entries.len());
        s.push_str("<?xml version=\"1.0\"?>\n");
        s.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
        s.push_str("  <Collection>\n");
        for (time, file) in &self.entries {
            if !time.is_finite() {
                return Err(invalid_input(format!(
                    "{}: snapshot \"{file}\" has non-finite time {time}",
                    path.display()
                )));
            }
            let _ = writeln!(
                s,
                "    <DataSet timestep=\"{time:e}\" group=\"\" part=\"0\" file=\"{}\"/>",
                xml_escape(file)
            );
        }
        s.push_str("  </Collection>\n");
        s.push_str("</VTKFile>\n");
        write_atomic_with(path, |w| w.write_all(s.as_bytes()))
    }
}

fn invalid_input(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg)
}

/// `e` with `context` (which names the path) in front, keeping its kind.
fn with_context(e: io::Error, context: impl FnOnce() -> String) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {e}", context()))
}

/// Escape the five XML special characters for use in a double-quoted attribute value.
fn xml_escape(s: &str) -> std::borrow::Cow<'_, str> {
    if !s.contains(['&', '<', '>', '"', '\'']) {
        return std::borrow::Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len() + 16);
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    std::borrow::Cow::Owned(out)
}

/// A temporary name next to `path`, unique within this process and across processes:
/// `.<file name>.<pid>.<counter>.tmp` in the same directory (so the rename stays on one file
/// system and is atomic).
fn temp_path(path: &Path) -> io::Result<PathBuf> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name().ok_or_else(|| {
        invalid_input(format!("{}: output path has no file name", path.display()))
    })?;
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.{k}.tmp", std::process::id()));
    Ok(path.with_file_name(tmp_name))
}

/// Write a file through `body` into a temporary file next to `path`, fsync it and rename it onto
/// `path`. On any failure the temporary file is removed and `path` is left as it was. Errors name
/// `path` (and the temporary file).
fn write_atomic_with(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = temp_path(path)?;
    let result = write_then_rename(path, &tmp, body);
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn write_then_rename(
    path: &Path,
    tmp: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let ctx = |what: &str| {
        let what = what.to_string();
        move || {
            format!(
                "{}: {what} temporary file {}",
                path.display(),
                tmp.display()
            )
        }
    };
    let file = File::create(tmp).map_err(|e| with_context(e, ctx("creating")))?;
    let mut w = BufWriter::with_capacity(1 << 16, file);
    body(&mut w).map_err(|e| with_context(e, ctx("writing")))?;
    let file = w
        .into_inner()
        .map_err(|e| with_context(e.into_error(), ctx("writing")))?;
    file.sync_all()
        .map_err(|e| with_context(e, ctx("syncing")))?;
    drop(file);
    std::fs::rename(tmp, path).map_err(|e| {
        with_context(e, || {
            format!(
                "{}: renaming temporary file {} onto it",
                path.display(),
                tmp.display()
            )
        })
    })
}
