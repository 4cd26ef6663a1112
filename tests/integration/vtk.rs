//! ParaView output (`deltasph::io::vtk`) against an independent, strict reader written here.
//!
//! The reader shares no code with the writer: it parses the XML header with a small hand-written
//! tag/attribute parser, checks every attribute the format needs, then walks the raw appended
//! block byte by byte (u64 byte count, then little-endian values) and compares every value bit for
//! bit with what was written.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

use deltasph::io::vtk::{PointField, PvdCollection, write_vtu};

// ------------------------------------------------------------------------------------------------
// A strict little XML parser: elements, double-quoted attributes, the five predefined entities,
// an optional `<?xml ...?>` declaration, whitespace between tags and nothing else.

#[derive(Debug, Clone)]
struct Elem {
    name: String,
    attrs: BTreeMap<String, String>,
    /// Names of the enclosing elements, outermost first.
    ancestors: Vec<String>,
}

impl Elem {
    fn parent(&self) -> &str {
        self.ancestors.last().map(|s| s.as_str()).unwrap_or("")
    }

    fn attr(&self, key: &str) -> &str {
        self.attrs
            .get(key)
            .unwrap_or_else(|| panic!("<{}> has no attribute {key}: {:?}", self.name, self.attrs))
    }

    /// The attribute names, sorted.
    fn keys(&self) -> Vec<&str> {
        self.attrs.keys().map(|s| s.as_str()).collect()
    }
}

fn is_name_start(c: u8) -> bool {
    c.is_ascii_alphabetic() || c == b'_' || c == b':'
}

fn is_name_char(c: u8) -> bool {
    is_name_start(c) || c.is_ascii_digit() || c == b'-' || c == b'.'
}

fn unescape(raw: &str) -> String {
    let mut out = String::new();
    let mut rest = raw;
    while let Some(k) = rest.find('&') {
        out.push_str(&rest[..k]);
        rest = &rest[k..];
        let end = rest
            .find(';')
            .unwrap_or_else(|| panic!("unterminated entity in {raw:?}"));
        out.push(match &rest[..=end] {
            "&amp;" => '&',
            "&lt;" => '<',
            "&gt;" => '>',
            "&quot;" => '"',
            "&apos;" => '\'',
            other => panic!("unknown entity {other} in {raw:?}"),
        });
        rest = &rest[end + 1..];
    }
    out.push_str(rest);
    out
}

/// Parse `text` strictly. Returns the start elements in document order and the names of the
/// elements still open at the end (outermost first).
fn parse_xml(text: &str) -> (Vec<Elem>, Vec<String>) {
    let b = text.as_bytes();
    let mut i = 0;
    let mut elems = Vec::new();
    let mut stack: Vec<String> = Vec::new();
    let skip_ws = |i: &mut usize| {
        while *i < b.len() && b[*i].is_ascii_whitespace() {
            *i += 1;
        }
    };
    let read_name = |i: &mut usize| -> String {
        let start = *i;
        assert!(
            *i < b.len() && is_name_start(b[*i]),
            "expected a name at byte {start}"
        );
        while *i < b.len() && is_name_char(b[*i]) {
            *i += 1;
        }
        text[start..*i].to_string()
    };

    if text.starts_with("<?xml") {
        let end = text.find("?>").expect("unterminated XML declaration");
        let decl = &text[..end + 2];
        assert!(
            decl == "<?xml version=\"1.0\"?>" || decl.starts_with("<?xml version=\"1.0\" "),
            "bad XML declaration {decl:?}"
        );
        i = end + 2;
    }
    loop {
        skip_ws(&mut i);
        if i == b.len() {
            break;
        }
        assert_eq!(b[i], b'<', "text content at byte {i}: {:?}", &text[i..]);
        i += 1;
        if i < b.len() && b[i] == b'/' {
            i += 1;
            let name = read_name(&mut i);
            skip_ws(&mut i);
            assert_eq!(b.get(i), Some(&b'>'), "bad end tag </{name}");
            i += 1;
            let open = stack
                .pop()
                .unwrap_or_else(|| panic!("</{name}> closes nothing"));
            assert_eq!(open, name, "</{name}> closes <{open}>");
            if stack.is_empty() {
                skip_ws(&mut i);
                assert_eq!(i, b.len(), "content after the root element");
                break;
            }
            continue;
        }
        assert!(
            elems.is_empty() || !stack.is_empty(),
            "a second root element at byte {i}"
        );
        let name = read_name(&mut i);
        let mut attrs = BTreeMap::new();
        let self_closing = loop {
            let before = i;
            skip_ws(&mut i);
            match b.get(i) {
                Some(b'/') => {
                    assert_eq!(b.get(i + 1), Some(&b'>'), "bad '/' in <{name}>");
                    i += 2;
                    break true;
                }
                Some(b'>') => {
                    i += 1;
                    break false;
                }
                Some(_) => {
                    assert!(i > before, "no space before an attribute in <{name}>");
                    let key = read_name(&mut i);
                    assert_eq!(
                        b.get(i),
                        Some(&b'='),
                        "attribute {key} of <{name}> has no '='"
                    );
                    assert_eq!(b.get(i + 1), Some(&b'"'), "attribute {key} is not quoted");
                    i += 2;
                    let len = text[i..]
                        .find('"')
                        .unwrap_or_else(|| panic!("unterminated attribute {key}"));
                    let raw = &text[i..i + len];
                    assert!(!raw.contains('<'), "'<' in attribute {key}");
                    i += len + 1;
                    let dup = attrs.insert(key.clone(), unescape(raw));
                    assert!(dup.is_none(), "duplicate attribute {key} in <{name}>");
                }
                None => panic!("unterminated <{name}"),
            }
        };
        elems.push(Elem {
            name: name.clone(),
            attrs,
            ancestors: stack.clone(),
        });
        if !self_closing {
            stack.push(name);
        }
    }
    (elems, stack)
}

// ------------------------------------------------------------------------------------------------
// The .vtu reader.

#[derive(Debug)]
struct Vtu {
    n: usize,
    /// (name, components, values) in header order.
    point_data: Vec<(String, usize, Vec<f64>)>,
    points: Vec<[f64; 3]>,
    connectivity: Vec<i64>,
    offsets: Vec<i64>,
    types: Vec<u8>,
}

struct ArrayDesc {
    parent: String,
    name: String,
    ty: String,
    components: usize,
    offset: usize,
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

fn read_vtu(path: &Path) -> Vtu {
    let bytes = std::fs::read(path).unwrap();
    let app = find(&bytes, b"<AppendedData").expect("no <AppendedData>");
    let header = std::str::from_utf8(&bytes[..app]).expect("header is not UTF-8");
    let (elems, open) = parse_xml(header);
    assert_eq!(
        open,
        ["VTKFile"],
        "only <VTKFile> may be open before <AppendedData>"
    );

    // <VTKFile>
    let root = &elems[0];
    assert_eq!(root.name, "VTKFile");
    assert_eq!(
        root.keys(),
        ["byte_order", "header_type", "type", "version"],
        "VTKFile attributes"
    );
    assert_eq!(root.attr("type"), "UnstructuredGrid");
    assert_eq!(root.attr("version"), "1.0");
    assert_eq!(root.attr("byte_order"), "LittleEndian");
    assert_eq!(root.attr("header_type"), "UInt64");

    // The element structure, in order.
    let structure: Vec<(&str, &str)> = elems
        .iter()
        .map(|e| (e.name.as_str(), e.parent()))
        .collect();
    let n_point_data = elems.iter().filter(|e| e.parent() == "PointData").count();
    let mut expected = vec![
        ("VTKFile", ""),
        ("UnstructuredGrid", "VTKFile"),
        ("Piece", "UnstructuredGrid"),
        ("PointData", "Piece"),
    ];
    expected.extend(std::iter::repeat_n(
        ("DataArray", "PointData"),
        n_point_data,
    ));
    expected.extend([
        ("Points", "Piece"),
        ("DataArray", "Points"),
        ("Cells", "Piece"),
        ("DataArray", "Cells"),
        ("DataArray", "Cells"),
        ("DataArray", "Cells"),
    ]);
    assert_eq!(structure, expected, "element structure");
    for e in &elems[1..] {
        assert_eq!(e.ancestors[0], "VTKFile");
    }
    assert_eq!(
        elems[1].keys(),
        Vec::<&str>::new(),
        "UnstructuredGrid attributes"
    );

    // <Piece>
    let piece = &elems[2];
    assert_eq!(piece.keys(), ["NumberOfCells", "NumberOfPoints"]);
    let n: usize = piece.attr("NumberOfPoints").parse().unwrap();
    let cells: usize = piece.attr("NumberOfCells").parse().unwrap();
    assert_eq!(n, cells, "one cell per point");

    // The DataArrays.
    let arrays: Vec<ArrayDesc> = elems
        .iter()
        .filter(|e| e.name == "DataArray")
        .map(|e| {
            assert_eq!(
                e.keys(),
                ["Name", "NumberOfComponents", "format", "offset", "type"],
                "DataArray attributes"
            );
            assert_eq!(e.attr("format"), "appended");
            let offset = e.attr("offset");
            assert!(
                offset.bytes().all(|c| c.is_ascii_digit()),
                "bad offset {offset:?}"
            );
            ArrayDesc {
                parent: e.parent().to_string(),
                name: e.attr("Name").to_string(),
                ty: e.attr("type").to_string(),
                components: e.attr("NumberOfComponents").parse().unwrap(),
                offset: offset.parse().unwrap(),
            }
        })
        .collect();
    for a in &arrays {
        assert!(a.components >= 1, "{}: zero components", a.name);
        match a.parent.as_str() {
            "PointData" => assert_eq!(a.ty, "Float64", "{}", a.name),
            "Points" => {
                assert_eq!(a.ty, "Float64", "Points type");
                assert_eq!(a.components, 3, "Points components");
            }
            "Cells" => {
                let ty = match a.name.as_str() {
                    "connectivity" | "offsets" => "Int64",
                    "types" => "UInt8",
                    other => panic!("unexpected Cells array {other}"),
                };
                assert_eq!(a.ty, ty, "{}", a.name);
                assert_eq!(a.components, 1, "{}", a.name);
            }
            p => panic!("DataArray inside <{p}>"),
        }
    }
    let mut cell_names: Vec<&str> = arrays
        .iter()
        .filter(|a| a.parent == "Cells")
        .map(|a| a.name.as_str())
        .collect();
    cell_names.sort_unstable();
    assert_eq!(cell_names, ["connectivity", "offsets", "types"]);

    // <AppendedData encoding="raw"> then whitespace then '_'.
    let rest = &bytes[app..];
    let gt = rest.iter().position(|&c| c == b'>').unwrap();
    let tag = std::str::from_utf8(&rest[..=gt]).unwrap();
    let (ad, ad_open) = parse_xml(tag);
    assert_eq!(ad.len(), 1);
    assert_eq!(ad_open, ["AppendedData"]);
    assert_eq!(ad[0].keys(), ["encoding"]);
    assert_eq!(ad[0].attr("encoding"), "raw");
    let mut k = gt + 1;
    while rest[k].is_ascii_whitespace() {
        k += 1;
    }
    assert_eq!(rest[k], b'_', "no '_' marker");
    let data = &rest[k + 1..];

    // Walk the appended block in offset order: contiguous, no gaps, no overlaps.
    let mut order: Vec<usize> = (0..arrays.len()).collect();
    order.sort_by_key(|&j| arrays[j].offset);
    let mut pos = 0usize;
    let mut decoded: Vec<&[u8]> = vec![&[]; arrays.len()];
    for &j in &order {
        let a = &arrays[j];
        assert_eq!(a.offset, pos, "{}: offset", a.name);
        let count = u64::from_le_bytes(data[pos..pos + 8].try_into().unwrap()) as usize;
        let size = match a.ty.as_str() {
            "Float64" | "Int64" => 8,
            "UInt8" => 1,
            t => panic!("type {t}"),
        };
        assert_eq!(count, n * a.components * size, "{}: byte count", a.name);
        pos += 8;
        assert!(pos + count <= data.len(), "{}: runs past the end", a.name);
        decoded[j] = &data[pos..pos + count];
        pos += count;
    }
    let tail = std::str::from_utf8(&data[pos..]).expect("tail is not UTF-8");
    let tail: String = tail.chars().filter(|c| !c.is_ascii_whitespace()).collect();
    assert_eq!(
        tail, "</AppendedData></VTKFile>",
        "the file must end after the last array"
    );

    let f64s = |raw: &[u8]| -> Vec<f64> {
        raw.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let i64s = |raw: &[u8]| -> Vec<i64> {
        raw.chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let by_name = |parent: &str, name: &str| -> &[u8] {
        let j = arrays
            .iter()
            .position(|a| a.parent == parent && a.name == name)
            .unwrap();
        decoded[j]
    };
    let point_data = arrays
        .iter()
        .zip(&decoded)
        .filter(|(a, _)| a.parent == "PointData")
        .map(|(a, raw)| (a.name.clone(), a.components, f64s(raw)))
        .collect();
    let points_raw = decoded[arrays.iter().position(|a| a.parent == "Points").unwrap()];
    let points = f64s(points_raw)
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    Vtu {
        n,
        point_data,
        points,
        connectivity: i64s(by_name("Cells", "connectivity")),
        offsets: i64s(by_name("Cells", "offsets")),
        types: by_name("Cells", "types").to_vec(),
    }
}

/// Write, read back strictly, and compare everything bit for bit.
fn round_trip(points: &[[f64; 3]], fields: &[PointField]) -> Vtu {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("snap.vtu");
    write_vtu(&path, points, fields).unwrap();
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["snap.vtu"], "only the final file is left");

    let v = read_vtu(&path);
    let n = points.len();
    assert_eq!(v.n, n);
    let bits = |xs: &[f64]| xs.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(v.points.len(), n);
    for (a, b) in v.points.iter().zip(points) {
        assert_eq!(bits(a), bits(b), "point {a:?} vs {b:?}");
    }
    assert_eq!(v.point_data.len(), fields.len());
    for ((name, comps, vals), f) in v.point_data.iter().zip(fields) {
        assert_eq!(name, f.name);
        assert_eq!(*comps, f.components, "{name}");
        assert_eq!(bits(vals), bits(f.values), "{name}");
    }
    assert_eq!(v.connectivity, (0..n as i64).collect::<Vec<_>>());
    assert_eq!(v.offsets, (1..=n as i64).collect::<Vec<_>>());
    assert_eq!(v.types, vec![1u8; n], "VTK_VERTEX cells");
    v
}

const AWKWARD: [f64; 14] = [
    -0.0,
    0.0,
    1e-300,
    1e300,
    PI,
    -PI,
    5e-324, // smallest subnormal
    -2.2250738585072014e-308,
    f64::MAX,
    f64::MIN,
    f64::EPSILON,
    1.0 / 3.0,
    -1e-310,
    0.1,
];

fn awkward(k: usize) -> f64 {
    AWKWARD[(k * 5 + 3) % AWKWARD.len()]
}

#[test]
fn awkward_values_round_trip_bit_for_bit() {
    let n = 9;
    let points: Vec<[f64; 3]> = (0..n)
        .map(|i| [awkward(3 * i), awkward(3 * i + 1), awkward(3 * i + 2)])
        .collect();
    let rho: Vec<f64> = (0..n).map(|i| awkward(i + 5)).collect();
    let vel: Vec<f64> = (0..3 * n).map(|i| awkward(i + 11)).collect();
    let id: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let odd: Vec<f64> = (0..n).map(|i| -awkward(i)).collect();
    let fields = [
        PointField {
            name: "rho",
            components: 1,
            values: &rho,
        },
        PointField {
            name: "velocity",
            components: 3,
            values: &vel,
        },
        PointField {
            name: "id",
            components: 1,
            values: &id,
        },
        PointField {
            name: "p<&\"'> ü",
            components: 1,
            values: &odd,
        },
    ];
    let v = round_trip(&points, &fields);
    assert_eq!(
        v.point_data[3].0, "p<&\"'> ü",
        "names are escaped and unescaped"
    );
    // Every awkward bit pattern really occurs among the points (5 is coprime with 14).
    for a in AWKWARD {
        assert!(
            v.points
                .iter()
                .flatten()
                .any(|x| x.to_bits() == a.to_bits()),
            "{a:e} is not among the points"
        );
    }
}

#[test]
fn many_points_with_random_bit_patterns() {
    let mut s = 0x1234_5678_9abc_def0u64;
    let mut next = || loop {
        // splitmix64, then keep only finite values (NaN payloads are not needed here).
        s = s.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        let x = f64::from_bits(z ^ (z >> 31));
        if x.is_finite() {
            return x;
        }
    };
    let n = 3001;
    let points: Vec<[f64; 3]> = (0..n).map(|_| [next(), next(), next()]).collect();
    let a: Vec<f64> = (0..3 * n).map(|_| next()).collect();
    let b: Vec<f64> = (0..n).map(|_| next()).collect();
    round_trip(
        &points,
        &[
            PointField {
                name: "a",
                components: 3,
                values: &a,
            },
            PointField {
                name: "b",
                components: 1,
                values: &b,
            },
        ],
    );
}

#[test]
fn zero_points() {
    round_trip(&[], &[]);
    round_trip(
        &[],
        &[
            PointField {
                name: "rho",
                components: 1,
                values: &[],
            },
            PointField {
                name: "velocity",
                components: 3,
                values: &[],
            },
        ],
    );
}

#[test]
fn one_point() {
    round_trip(&[[-0.0, 1e-300, PI]], &[]);
    round_trip(
        &[[1e300, -0.0, 0.5]],
        &[
            PointField {
                name: "rho",
                components: 1,
                values: &[1000.0],
            },
            PointField {
                name: "velocity",
                components: 3,
                values: &[-0.0, 1e-300, -PI],
            },
        ],
    );
}

#[test]
fn wrong_field_length_is_an_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.vtu");
    let points = [[0.0; 3]; 4];
    for (name, components, len) in [("pressure", 1, 3), ("velocity", 3, 4), ("empty", 0, 0)] {
        let values = vec![1.0; len];
        let ok = [0.0; 4];
        let fields = [
            PointField {
                name: "good",
                components: 1,
                values: &ok,
            },
            PointField {
                name,
                components,
                values: &values,
            },
        ];
        let e = write_vtu(&path, &points, &fields).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput, "{e}");
        assert!(e.to_string().contains(name), "{e}");
        assert!(!path.exists());
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "no file at all"
        );
    }

    // A failed write leaves an earlier good file untouched.
    write_vtu(&path, &points, &[]).unwrap();
    let before = std::fs::read(&path).unwrap();
    let short = [1.0; 2];
    let fields = [PointField {
        name: "short",
        components: 1,
        values: &short,
    }];
    assert!(write_vtu(&path, &points, &fields).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn io_errors_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no_such_dir").join("snap.vtu");
    let e = write_vtu(&path, &[[0.0; 3]], &[]).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::NotFound, "{e}");
    assert!(e.to_string().contains(&path.display().to_string()), "{e}");

    let pvd = dir.path().join("no_such_dir").join("run.pvd");
    let e = PvdCollection::new().write(&pvd).unwrap_err();
    assert!(e.to_string().contains(&pvd.display().to_string()), "{e}");
}

#[test]
fn overwriting_replaces_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("snap.vtu");
    write_vtu(&path, &[[1.0, 2.0, 3.0]; 5], &[]).unwrap();
    write_vtu(&path, &[[4.0, 5.0, 6.0]; 2], &[]).unwrap();
    let v = read_vtu(&path);
    assert_eq!(v.n, 2);
    assert_eq!(v.points, [[4.0, 5.0, 6.0]; 2]);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

// ------------------------------------------------------------------------------------------------
// The .pvd reader.

/// (timestep attribute, file attribute) of each DataSet, in order.
fn read_pvd(path: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let (elems, open) = parse_xml(&text);
    assert!(open.is_empty(), "unclosed elements {open:?}");
    let root = &elems[0];
    assert_eq!(root.name, "VTKFile");
    assert_eq!(root.keys(), ["byte_order", "type", "version"]);
    assert_eq!(root.attr("type"), "Collection");
    assert_eq!(root.attr("version"), "0.1");
    assert_eq!(root.attr("byte_order"), "LittleEndian");
    assert_eq!(elems[1].name, "Collection");
    assert_eq!(elems[1].ancestors, ["VTKFile"]);
    assert_eq!(elems[1].keys(), Vec::<&str>::new());
    elems[2..]
        .iter()
        .map(|e| {
            assert_eq!(e.name, "DataSet");
            assert_eq!(e.ancestors, ["VTKFile", "Collection"]);
            assert_eq!(e.keys(), ["file", "group", "part", "timestep"]);
            assert_eq!(e.attr("group"), "");
            assert_eq!(e.attr("part"), "0");
            (e.attr("timestep").to_string(), e.attr("file").to_string())
        })
        .collect()
}

#[test]
fn pvd_lists_times_and_files_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.pvd");
    let times = [
        0.0,
        -0.0,
        0.1,
        1.0 / 3.0,
        1e-300,
        1e300,
        5e-324,
        2.5e-3,
        PI,
        123456.789,
    ];
    let mut pvd = PvdCollection::new();
    assert_eq!(pvd.len(), 0);
    for (k, t) in times.iter().enumerate() {
        pvd.push(*t, format!("particles/{k:06}.vtu"));
    }
    pvd.push(7.0, "odd & <name>.vtu".to_string());
    assert_eq!(pvd.len(), times.len() + 1);
    pvd.write(&path).unwrap();

    let sets = read_pvd(&path);
    assert_eq!(sets.len(), times.len() + 1);
    for (k, t) in times.iter().enumerate() {
        let parsed: f64 = sets[k].0.parse().unwrap();
        assert_eq!(
            parsed.to_bits(),
            t.to_bits(),
            "time {t} written as {}",
            sets[k].0
        );
        assert_eq!(sets[k].1, format!("particles/{k:06}.vtu"));
    }
    assert_eq!(sets[times.len()].1, "odd & <name>.vtu");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary file left"
    );

    // Rewriting after more pushes (as a running simulation does) keeps the order.
    pvd.push(8.0, "particles/last.vtu".to_string());
    pvd.write(&path).unwrap();
    let sets = read_pvd(&path);
    assert_eq!(sets.len(), times.len() + 2);
    assert_eq!(sets.last().unwrap().1, "particles/last.vtu");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn empty_pvd_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.pvd");
    PvdCollection::new().write(&path).unwrap();
    assert!(read_pvd(&path).is_empty());
}

// ------------------------------------------------------------------------------------------------
// Optional: xmllint agrees that the XML parts are well-formed (skipped when it is not installed).

#[test]
fn xmllint_accepts_the_xml_parts() {
    let have = std::process::Command::new("xmllint")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let vtu = dir.path().join("snap.vtu");
    let rho = [1.0, 2.0];
    write_vtu(
        &vtu,
        &[[0.0; 3], [1.0; 3]],
        &[PointField {
            name: "a<&>\"b",
            components: 1,
            values: &rho,
        }],
    )
    .unwrap();
    let bytes = std::fs::read(&vtu).unwrap();
    let app = find(&bytes, b"<AppendedData").unwrap();
    let mut header = bytes[..app].to_vec();
    header.extend_from_slice(b"</VTKFile>\n");
    let header_path = dir.path().join("header.xml");
    std::fs::write(&header_path, header).unwrap();

    let pvd = dir.path().join("run.pvd");
    let mut c = PvdCollection::new();
    c.push(0.5, "particles/000000.vtu".to_string());
    c.push(1.0, "a&b.vtu".to_string());
    c.write(&pvd).unwrap();

    for p in [&header_path, &pvd] {
        let out = std::process::Command::new("xmllint")
            .arg("--noout")
            .arg(p)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "xmllint {}: {}",
            p.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn time_field_data_and_integer_ids() {
    // ParaView reads TIME from a lone file; ids are integers
    use deltasph::io::vtk::{VtuExtras, write_vtu_with};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.vtu");
    let points = [[0.0, 1.0, 0.0], [2.0, 3.0, 0.0], [4.0, 5.0, 0.0]];
    let h = [0.1, 0.1, 0.1];
    let ids = [7u32, 0, 4_000_000_000];
    let fields = [PointField {
        name: "smoothing_length",
        components: 1,
        values: &h,
    }];
    let extras = VtuExtras {
        time: Some(1.25e-3),
        ids: Some(&ids),
    };
    write_vtu_with(&path, &points, &fields, &extras).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let start = find(&bytes, b"<AppendedData encoding=\"raw\">\n_").unwrap() + 31;
    let head = String::from_utf8_lossy(&bytes[..start - 1]).into_owned();
    let (elems, errors) = parse_xml(&format!("{head}</AppendedData></VTKFile>"));
    assert!(errors.is_empty(), "{errors:?}");
    let offset = |name: &str| -> usize {
        let e = elems
            .iter()
            .find(|e| e.name == "DataArray" && e.attrs.get("Name").is_some_and(|n| n == name))
            .unwrap_or_else(|| panic!("no array {name}"));
        e.attr("offset").parse().unwrap()
    };
    let named = |n: &str| {
        elems
            .iter()
            .find(|e| e.attrs.get("Name").is_some_and(|x| x == n))
            .unwrap()
    };
    let time = named("TIME");
    assert_eq!(time.attr("NumberOfTuples"), "1");
    let at = |o: usize, k: usize| -> [u8; 8] {
        bytes[start + o + 8 + 8 * k..start + o + 16 + 8 * k]
            .try_into()
            .unwrap()
    };
    assert_eq!(f64::from_le_bytes(at(offset("TIME"), 0)), 1.25e-3);
    let id = named("id");
    assert_eq!(id.attr("type"), "Int64");
    for (k, &i) in ids.iter().enumerate() {
        assert_eq!(i64::from_le_bytes(at(offset("id"), k)), i as i64);
    }
    assert_eq!(f64::from_le_bytes(at(offset("smoothing_length"), 2)), 0.1);
    // a wrong id count is refused
    let bad = VtuExtras {
        time: None,
        ids: Some(&ids[..2]),
    };
    assert!(write_vtu_with(&dir.path().join("b.vtu"), &points, &fields, &bad).is_err());
}
