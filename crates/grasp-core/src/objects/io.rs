//! Loading triangle meshes from Wavefront OBJ (`tobj`), STL (`stl_io`) and PLY (`ply-rs-bw`)
//! files, and writing them back.
//!
//! The parsers are wrapped so that hostile input ends in a [`MeshError`]: only regular files
//! are read (a FIFO or a device is refused unread), sizes and counts are capped before the
//! parsers allocate, non-finite coordinates are located by line (OBJ, ASCII PLY), vertex (PLY)
//! or triangle (STL), a binary STL must be exactly as long as its header says, text saved as
//! `.stl` is named as such, and a panic inside a parser is caught and reported.
//!
//! What the parsers return is repaired ([`TriangleMesh::repair`]) unless
//! [`LoadOptions::repair`] is off, in which case it is only validated.

use std::collections::HashMap;
use std::io::{BufRead, Cursor, Read};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use nalgebra::Point3;

use super::mesh::{LoadOptions, MeshError, TriangleMesh};
use super::repair::RepairReport;
use crate::bounded_read::{self, ReadError};

/// The mesh file formats read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ.
    Obj,
    /// STL, ASCII or binary.
    Stl,
    /// PLY (Stanford), ASCII or binary of either byte order.
    Ply,
}

impl MeshFormat {
    /// The format of `path` by its extension (case-insensitive), `None` for other extensions.
    pub fn of_path(path: &Path) -> Option<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("obj") => Some(Self::Obj),
            Some("stl") => Some(Self::Stl),
            Some("ply") => Some(Self::Ply),
            _ => None,
        }
    }
}

/// Loads an OBJ, STL or PLY file, chosen by extension (case-insensitive), scaled to metres
/// and repaired (or only validated) with `options`.
pub fn load_mesh(path: &Path, options: &LoadOptions) -> Result<TriangleMesh, MeshError> {
    load_mesh_with_repairs(path, options).map(|(mesh, _)| mesh)
}

/// [`load_mesh`], with the report of what the repair changed.
pub fn load_mesh_with_repairs(
    path: &Path,
    options: &LoadOptions,
) -> Result<(TriangleMesh, RepairReport), MeshError> {
    let Some(format) = MeshFormat::of_path(path) else {
        return Err(MeshError::UnsupportedFormat {
            file: path.display().to_string(),
        });
    };
    let bytes = read_capped(path, options)?;
    parse_with_repairs(&path.display().to_string(), &bytes, format, options)
}

/// Parses mesh bytes held in memory (`file` labels the errors), scaled, then repaired or
/// validated as [`load_mesh_with_repairs`] does.
pub fn parse_with_repairs(
    file: &str,
    bytes: &[u8],
    format: MeshFormat,
    options: &LoadOptions,
) -> Result<(TriangleMesh, RepairReport), MeshError> {
    check_scale(file, options)?;
    let (vertices, triangles) = match format {
        MeshFormat::Obj => raw_obj(file, bytes, options)?,
        MeshFormat::Stl => raw_stl(file, bytes, options)?,
        MeshFormat::Ply => raw_ply(file, bytes, options)?,
    };
    finish(file, vertices, triangles, options)
}

/// Loads a Wavefront OBJ file (all objects and groups merged, polygons fan-triangulated).
pub fn load_obj(path: &Path, options: &LoadOptions) -> Result<TriangleMesh, MeshError> {
    let bytes = read_capped(path, options)?;
    parse_obj(&path.display().to_string(), &bytes, options)
}

/// Loads an ASCII or binary STL file; identical vertex positions are welded so that the
/// watertightness check sees shared edges.
pub fn load_stl(path: &Path, options: &LoadOptions) -> Result<TriangleMesh, MeshError> {
    let bytes = read_capped(path, options)?;
    parse_stl(&path.display().to_string(), &bytes, options)
}

/// Loads an ASCII or binary PLY file (the `vertex` element's `x`, `y`, `z` and the `face`
/// element's `vertex_indices` or `vertex_index` lists; polygons fan-triangulated; other
/// elements and properties skipped).
pub fn load_ply(path: &Path, options: &LoadOptions) -> Result<TriangleMesh, MeshError> {
    let bytes = read_capped(path, options)?;
    parse_ply(&path.display().to_string(), &bytes, options)
}

fn read_capped(path: &Path, options: &LoadOptions) -> Result<Vec<u8>, MeshError> {
    let file = path.display().to_string();
    bounded_read::read_regular(path, options.max_file_bytes).map_err(|e| match e {
        ReadError::Io(source) => MeshError::Io { file, source },
        ReadError::NotRegular(kind) => MeshError::NotRegularFile { file, kind },
        ReadError::TooLarge { bytes, limit } => MeshError::FileTooLarge { file, bytes, limit },
    })
}

/// A `BufRead` that counts the lines handed out, so that a parser error can be located.
struct LineCounter<R> {
    inner: R,
    newlines: usize,
    mid_line: bool,
}

impl<R: BufRead> LineCounter<R> {
    /// The 1-based line the parser is on (the one it consumed last).
    fn line(&self) -> usize {
        self.newlines + usize::from(self.mid_line)
    }
}

impl<R: BufRead> Read for LineCounter<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count(&buf[..n]);
        Ok(n)
    }
}

impl<R: BufRead> LineCounter<R> {
    fn count(&mut self, consumed: &[u8]) {
        if let Some(&last) = consumed.last() {
            self.newlines += consumed.iter().filter(|&&b| b == b'\n').count();
            self.mid_line = last != b'\n';
        }
    }
}

impl<R: BufRead> BufRead for LineCounter<R> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        self.inner.fill_buf()
    }

    fn consume(&mut self, amt: usize) {
        let consumed: Vec<u8> = match self.inner.fill_buf() {
            Ok(buf) => buf[..amt.min(buf.len())].to_vec(),
            Err(_) => Vec::new(),
        };
        self.count(&consumed);
        self.inner.consume(amt);
    }
}

/// Cheap pass over OBJ text before `tobj` runs: caps the counts, finds non-finite vertex
/// coordinates and faces that refer to undefined vertices, each with its line.
fn prescan_obj(file: &str, bytes: &[u8], options: &LoadOptions) -> Result<(), MeshError> {
    let mut vertices = 0usize;
    let mut triangles = 0usize;
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = i + 1;
        let text = String::from_utf8_lossy(raw);
        let mut tokens = text.split_whitespace();
        match tokens.next() {
            Some("v") => {
                vertices += 1;
                if vertices > options.max_vertices {
                    return Err(MeshError::TooManyVertices {
                        file: file.to_owned(),
                        limit: options.max_vertices,
                    });
                }
                for tok in tokens.take(3) {
                    // Unparsable tokens are left to tobj, which reports them as parse errors.
                    if let Ok(v) = tok.parse::<f64>() {
                        if !v.is_finite() {
                            return Err(MeshError::NonFiniteVertex {
                                file: file.to_owned(),
                                line: Some(line),
                                vertex: None,
                                triangle: None,
                            });
                        }
                    }
                }
            }
            Some("f") => {
                let mut corners = 0usize;
                for tok in tokens {
                    corners += 1;
                    let index = tok.split('/').next().unwrap_or("");
                    let Ok(k) = index.parse::<i64>() else {
                        return Err(MeshError::Parse {
                            file: file.to_owned(),
                            line: Some(line),
                            message: format!("invalid face vertex index {index:?}"),
                        });
                    };
                    let defined = vertices as i64;
                    let ok = (k > 0 && k <= defined) || (k < 0 && -k <= defined);
                    if !ok {
                        return Err(MeshError::Parse {
                            file: file.to_owned(),
                            line: Some(line),
                            message: format!(
                                "face refers to vertex {k}, but {defined} vertices are defined before it"
                            ),
                        });
                    }
                }
                if corners < 3 {
                    return Err(MeshError::Parse {
                        file: file.to_owned(),
                        line: Some(line),
                        message: format!("face with {corners} vertices"),
                    });
                }
                triangles += corners - 2;
                if triangles > options.max_triangles {
                    return Err(MeshError::TooManyTriangles {
                        file: file.to_owned(),
                        limit: options.max_triangles,
                    });
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Parses OBJ text held in memory; `file` labels the errors.
pub fn parse_obj(
    file: &str,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<TriangleMesh, MeshError> {
    parse_with_repairs(file, bytes, MeshFormat::Obj, options).map(|(mesh, _)| mesh)
}

fn raw_obj(file: &str, bytes: &[u8], options: &LoadOptions) -> Result<RawMesh, MeshError> {
    prescan_obj(file, bytes, options)?;
    // The struct update stays: tobj's `merging`/`reordering` features (enabled by any other
    // crate in a build) add fields.
    #[allow(clippy::needless_update)]
    let load_options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let mut reader = LineCounter {
        inner: Cursor::new(bytes),
        newlines: 0,
        mid_line: false,
    };
    let result = catch_unwind(AssertUnwindSafe(|| {
        // Materials are irrelevant to collision geometry; never open files the OBJ names.
        tobj::load_obj_buf(&mut reader, &load_options, |_| {
            Err(tobj::LoadError::OpenFileFailed)
        })
    }));
    let (models, _materials) = match result {
        Err(_) => {
            return Err(MeshError::ParserPanic {
                file: file.to_owned(),
                parser: "tobj",
            })
        }
        Ok(Err(e)) => {
            return Err(MeshError::Parse {
                file: file.to_owned(),
                line: Some(reader.line()),
                message: e.to_string(),
            })
        }
        Ok(Ok(v)) => v,
    };
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let offset = vertices.len();
        vertices.extend(
            m.positions
                .chunks_exact(3)
                .map(|c| Point3::new(c[0], c[1], c[2])),
        );
        for t in m.indices.chunks_exact(3) {
            let idx = |i: u32| -> Result<u32, MeshError> {
                u32::try_from(offset + i as usize).map_err(|_| MeshError::TooManyVertices {
                    file: file.to_owned(),
                    limit: options.max_vertices,
                })
            };
            triangles.push([idx(t[0])?, idx(t[1])?, idx(t[2])?]);
        }
    }
    Ok((vertices, triangles))
}

/// Parses STL (ASCII or binary) held in memory; `file` labels the errors.
pub fn parse_stl(
    file: &str,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<TriangleMesh, MeshError> {
    parse_with_repairs(file, bytes, MeshFormat::Stl, options).map(|(mesh, _)| mesh)
}

fn raw_stl(file: &str, bytes: &[u8], options: &LoadOptions) -> Result<RawMesh, MeshError> {
    if bytes.is_empty() {
        return Err(MeshError::Empty {
            file: file.to_owned(),
        });
    }
    let announced = (bytes.len() >= 84)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64);
    // Many binary exporters start the 80-byte header with "solid", so the size rule decides
    // first: a binary STL is exactly 84 + 50 n bytes.
    let exact_binary = announced.is_some_and(|n| 84 + 50 * n == bytes.len() as u64);
    let looks_ascii = bytes.trim_ascii_start().starts_with(b"solid");
    if !exact_binary && !looks_ascii && is_text(bytes) {
        // Read as binary, text would give a triangle count made of four of its letters.
        return Err(MeshError::MisnamedText {
            file: file.to_owned(),
            obj: looks_like_obj(bytes),
        });
    }
    let data: Vec<u8> = if exact_binary || !looks_ascii {
        let Some(n) = announced else {
            return Err(MeshError::Truncated {
                file: file.to_owned(),
                triangles: 0,
                expected: 84,
                actual: bytes.len() as u64,
            });
        };
        if n > options.max_triangles as u64 {
            return Err(MeshError::TooManyTriangles {
                file: file.to_owned(),
                limit: options.max_triangles,
            });
        }
        let expected = 84 + 50 * n;
        if (bytes.len() as u64) < expected {
            return Err(MeshError::Truncated {
                file: file.to_owned(),
                triangles: n,
                expected,
                actual: bytes.len() as u64,
            });
        }
        if (bytes.len() as u64) > expected {
            // A header that undercounts would hide the rest of the surface.
            return Err(MeshError::SizeMismatch {
                file: file.to_owned(),
                triangles: n,
                expected,
                actual: bytes.len() as u64,
            });
        }
        let mut d = bytes.to_vec();
        // stl_io probes for "solid " to pick its ASCII reader; the header carries no data, so
        // blank it to force the binary reader.
        d[..80].fill(b' ');
        d
    } else {
        // stl_io wants "solid " with a space; "solid\n" (no name) is common and valid.
        let start = bytes.len() - bytes.trim_ascii_start().len();
        let mut d = b"solid ".to_vec();
        d.extend_from_slice(&bytes[start + 5..]);
        d
    };
    let mut cursor = Cursor::new(data);
    let result = catch_unwind(AssertUnwindSafe(|| {
        read_stl_triangles(file, &mut cursor, options)
    }));
    match result {
        Err(_) => Err(MeshError::ParserPanic {
            file: file.to_owned(),
            parser: "stl_io",
        }),
        Ok(r) => r,
    }
}

/// Whether the start of `bytes` is text (printable ASCII, whitespace or UTF-8): a binary STL
/// has control bytes at the latest in its triangle count, whose top byte is 0 below 2^24.
fn is_text(bytes: &[u8]) -> bool {
    bytes
        .iter()
        .take(4096)
        .all(|&b| (b >= 0x20 && b != 0x7f) || matches!(b, b'\t' | b'\n' | b'\r'))
}

/// Whether text has Wavefront OBJ vertex or face lines.
fn looks_like_obj(bytes: &[u8]) -> bool {
    bytes.split(|&b| b == b'\n').any(|line| {
        let mut tokens = line
            .split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty());
        matches!(tokens.next(), Some(b"v" | b"f" | b"vn" | b"vt"))
    })
}

type RawMesh = (Vec<Point3<f64>>, Vec<[u32; 3]>);

fn read_stl_triangles(
    file: &str,
    cursor: &mut Cursor<Vec<u8>>,
    options: &LoadOptions,
) -> Result<RawMesh, MeshError> {
    let parse = |message: String| MeshError::Parse {
        file: file.to_owned(),
        line: None,
        message,
    };
    let reader = stl_io::create_stl_reader(cursor).map_err(|e| parse(e.to_string()))?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    let mut welded: HashMap<[u32; 3], u32> = HashMap::new();
    for (ti, tri) in reader.enumerate() {
        if ti >= options.max_triangles {
            return Err(MeshError::TooManyTriangles {
                file: file.to_owned(),
                limit: options.max_triangles,
            });
        }
        let tri = tri.map_err(|e| parse(format!("triangle {ti}: {e}")))?;
        let mut idx = [0u32; 3];
        for (k, v) in tri.vertices.iter().enumerate() {
            let c = [v[0], v[1], v[2]];
            if !c.iter().all(|x| x.is_finite()) {
                return Err(MeshError::NonFiniteVertex {
                    file: file.to_owned(),
                    line: None,
                    vertex: None,
                    triangle: Some(ti),
                });
            }
            // Weld on exact bits (after mapping -0 to +0): STL repeats every shared corner.
            let key = c.map(|x| (x + 0.0).to_bits());
            let next = vertices.len();
            let i = *welded.entry(key).or_insert_with(|| next as u32);
            if i as usize == next {
                if next >= options.max_vertices {
                    return Err(MeshError::TooManyVertices {
                        file: file.to_owned(),
                        limit: options.max_vertices,
                    });
                }
                vertices.push(Point3::new(
                    f64::from(c[0]),
                    f64::from(c[1]),
                    f64::from(c[2]),
                ));
            }
            idx[k] = i;
        }
        triangles.push(idx);
    }
    Ok((vertices, triangles))
}

/// Parses PLY (ASCII or binary) held in memory; `file` labels the errors.
pub fn parse_ply(
    file: &str,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<TriangleMesh, MeshError> {
    parse_with_repairs(file, bytes, MeshFormat::Ply, options).map(|(mesh, _)| mesh)
}

/// Longest PLY header read (a header names elements and properties, it holds no data).
const MAX_PLY_HEADER_BYTES: usize = 1 << 20;

/// What the header of a PLY file announces, as far as the caps need it.
struct PlyHeaderScan {
    /// Lines of the header, `end_header` included.
    lines: usize,
    /// Elements in file order with their announced counts.
    elements: Vec<(String, u64)>,
}

/// Reads the PLY header text before `ply-rs` does, to refuse counts above the caps before it
/// allocates or loops, and to name what is wrong with the lines it is on.
fn prescan_ply(
    file: &str,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<PlyHeaderScan, MeshError> {
    let parse = |line: usize, message: String| MeshError::Parse {
        file: file.to_owned(),
        line: Some(line),
        message,
    };
    let head = &bytes[..bytes.len().min(MAX_PLY_HEADER_BYTES)];
    let mut elements = Vec::new();
    for (i, raw) in head.split(|&b| b == b'\n').enumerate() {
        let line = i + 1;
        let text = String::from_utf8_lossy(raw);
        let mut tokens = text.split_whitespace();
        let first = tokens.next();
        if i == 0 {
            if first != Some("ply") || tokens.next().is_some() {
                return Err(parse(
                    line,
                    "not a PLY file (it must start with \"ply\")".into(),
                ));
            }
            continue;
        }
        match first {
            Some("end_header") => {
                return Ok(PlyHeaderScan {
                    lines: line,
                    elements,
                })
            }
            Some("element") => {
                let name = tokens.next().unwrap_or("").to_owned();
                let Some(count) = tokens.next().and_then(|c| c.parse::<u64>().ok()) else {
                    return Err(parse(
                        line,
                        format!("element {name:?} without a valid count"),
                    ));
                };
                let vertices = options.max_vertices;
                let triangles = options.max_triangles;
                let refused = match name.as_str() {
                    "vertex" => (count > vertices as u64).then(|| MeshError::TooManyVertices {
                        file: file.to_owned(),
                        limit: vertices,
                    }),
                    "face" => (count > triangles as u64).then(|| MeshError::TooManyTriangles {
                        file: file.to_owned(),
                        limit: triangles,
                    }),
                    // Other elements (edges, materials, ...) are skipped, but reading them
                    // still costs a step each.
                    _ => {
                        let limit = vertices.saturating_add(triangles);
                        (count > limit as u64).then(|| {
                            parse(
                                line,
                                format!(
                                    "element {name:?} announces {count} entries, above the \
                                     limit of {limit}"
                                ),
                            )
                        })
                    }
                };
                if let Some(e) = refused {
                    return Err(e);
                }
                elements.push((name, count));
            }
            _ => {}
        }
    }
    Err(MeshError::Parse {
        file: file.to_owned(),
        line: None,
        message: format!("no end_header within the first {MAX_PLY_HEADER_BYTES} bytes"),
    })
}

/// A PLY scalar as f64 (`None` for a list).
fn ply_scalar(p: &ply_rs_bw::ply::Property) -> Option<f64> {
    use ply_rs_bw::ply::Property as P;
    Some(match *p {
        P::Char(v) => f64::from(v),
        P::UChar(v) => f64::from(v),
        P::Short(v) => f64::from(v),
        P::UShort(v) => f64::from(v),
        P::Int(v) => f64::from(v),
        P::UInt(v) => f64::from(v),
        P::Float(v) => f64::from(v),
        P::Double(v) => v,
        _ => return None,
    })
}

/// A PLY integer list as i64 (`None` for a scalar or a float list).
fn ply_index_list(p: ply_rs_bw::ply::Property) -> Option<Vec<i64>> {
    use ply_rs_bw::ply::Property as P;
    Some(match p {
        P::ListChar(v) => v.into_iter().map(i64::from).collect(),
        P::ListUChar(v) => v.into_iter().map(i64::from).collect(),
        P::ListShort(v) => v.into_iter().map(i64::from).collect(),
        P::ListUShort(v) => v.into_iter().map(i64::from).collect(),
        P::ListInt(v) => v.into_iter().map(i64::from).collect(),
        P::ListUInt(v) => v.into_iter().map(i64::from).collect(),
        _ => return None,
    })
}

/// One PLY vertex: its position (other properties, such as normals and colours, are skipped).
#[derive(Default)]
struct PlyVertex([f64; 3]);

impl ply_rs_bw::ply::PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(
        &mut self,
        name: &str,
        property: ply_rs_bw::ply::Property,
    ) -> ply_rs_bw::ply::PropertyAccessResult {
        use ply_rs_bw::ply::PropertyAccessResult as R;
        let k = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return R::Ignored,
        };
        match ply_scalar(&property) {
            Some(v) => {
                self.0[k] = v;
                R::Set
            }
            None => R::UnsupportedType,
        }
    }
}

/// One PLY face: its vertex indices.
#[derive(Default)]
struct PlyFace(Vec<i64>);

impl ply_rs_bw::ply::PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(
        &mut self,
        name: &str,
        property: ply_rs_bw::ply::Property,
    ) -> ply_rs_bw::ply::PropertyAccessResult {
        use ply_rs_bw::ply::PropertyAccessResult as R;
        if name != "vertex_indices" && name != "vertex_index" {
            return R::Ignored;
        }
        match ply_index_list(property) {
            Some(v) => {
                self.0 = v;
                R::Set
            }
            None => R::UnsupportedType,
        }
    }
}

/// An element read only to step over it.
struct PlySkip;

impl ply_rs_bw::ply::PropertyAccess for PlySkip {
    fn new() -> Self {
        PlySkip
    }
}

fn raw_ply(file: &str, bytes: &[u8], options: &LoadOptions) -> Result<RawMesh, MeshError> {
    use ply_rs_bw::parser::{Parser, Reader};
    use ply_rs_bw::ply::{Encoding, PropertyType};

    if bytes.is_empty() {
        return Err(MeshError::Empty {
            file: file.to_owned(),
        });
    }
    let scan = prescan_ply(file, bytes, options)?;
    let parse = |line: Option<usize>, message: String| MeshError::Parse {
        file: file.to_owned(),
        line,
        message,
    };
    // ply-rs writes "Line N: ..." itself; the line goes in the error's own field.
    let ply_err = |e: ply_rs_bw::parser::ParseError| {
        let text = e.to_string();
        let message = match (e.line(), text.split_once(": ")) {
            (Some(_), Some((head, rest))) if head.starts_with("Line ") => rest.to_owned(),
            _ => text,
        };
        parse(e.line(), message)
    };
    let result = catch_unwind(AssertUnwindSafe(|| -> Result<RawMesh, MeshError> {
        let mut reader = Reader::new(Cursor::new(bytes));
        let header = Parser::<PlySkip>::new()
            .read_header(&mut reader)
            .map_err(ply_err)?;
        let ascii = header.encoding == Encoding::Ascii;
        let Some(vertex_def) = header.elements.get("vertex") else {
            return Err(parse(None, "no vertex element".into()));
        };
        for axis in ["x", "y", "z"] {
            match vertex_def.properties.get(axis).map(|p| &p.data_type) {
                Some(PropertyType::Scalar(_)) => {}
                Some(PropertyType::List(..)) => {
                    return Err(parse(None, format!("vertex property {axis} is a list")))
                }
                None => {
                    return Err(parse(
                        None,
                        format!("vertex element has no property {axis}"),
                    ))
                }
            }
        }
        if let Some(face_def) = header.elements.get("face") {
            let list = face_def
                .properties
                .get("vertex_indices")
                .or_else(|| face_def.properties.get("vertex_index"));
            if !matches!(list.map(|p| &p.data_type), Some(PropertyType::List(..))) {
                return Err(parse(
                    None,
                    "face element has no vertex_indices (or vertex_index) list".into(),
                ));
            }
        }
        let mut vertices = Vec::new();
        let mut faces = Vec::new();
        // Body line of the first vertex (ASCII: one element a line, in header order).
        let mut vertex_line = scan.lines + 1;
        let mut before_vertices = true;
        for (name, def) in &header.elements {
            match name.as_str() {
                "vertex" => {
                    before_vertices = false;
                    vertices = Parser::<PlyVertex>::new()
                        .read_payload_for_element(&mut reader, def, &header)
                        .map_err(ply_err)?;
                }
                "face" => {
                    faces = Parser::<PlyFace>::new()
                        .read_payload_for_element(&mut reader, def, &header)
                        .map_err(ply_err)?;
                }
                _ => {
                    Parser::<PlySkip>::new()
                        .read_payload_for_element(&mut reader, def, &header)
                        .map_err(ply_err)?;
                }
            }
            if before_vertices {
                let count = scan
                    .elements
                    .iter()
                    .find(|(n, _)| n == name)
                    .map_or(0, |e| e.1 as usize);
                vertex_line = vertex_line.saturating_add(count);
            }
        }
        let mut points = Vec::with_capacity(vertices.len());
        for (i, v) in vertices.iter().enumerate() {
            if !v.0.iter().all(|c| c.is_finite()) {
                return Err(MeshError::NonFiniteVertex {
                    file: file.to_owned(),
                    line: ascii.then(|| vertex_line + i),
                    vertex: Some(i),
                    triangle: None,
                });
            }
            points.push(Point3::new(v.0[0], v.0[1], v.0[2]));
        }
        let mut triangles = Vec::new();
        for (fi, face) in faces.iter().enumerate() {
            if face.0.len() < 3 {
                return Err(parse(
                    None,
                    format!("face {fi} has {} vertices", face.0.len()),
                ));
            }
            let mut idx = Vec::with_capacity(face.0.len());
            for &k in &face.0 {
                let Ok(k) = u32::try_from(k) else {
                    return Err(parse(None, format!("face {fi} refers to vertex {k}")));
                };
                idx.push(k);
            }
            for j in 1..idx.len() - 1 {
                if triangles.len() >= options.max_triangles {
                    return Err(MeshError::TooManyTriangles {
                        file: file.to_owned(),
                        limit: options.max_triangles,
                    });
                }
                triangles.push([idx[0], idx[j], idx[j + 1]]);
            }
        }
        Ok((points, triangles))
    }));
    match result {
        Err(_) => Err(MeshError::ParserPanic {
            file: file.to_owned(),
            parser: "ply-rs",
        }),
        Ok(r) => r,
    }
}

fn check_scale(file: &str, options: &LoadOptions) -> Result<(), MeshError> {
    let s = options.unit_scale;
    if s.is_finite() && s > 0.0 {
        Ok(())
    } else {
        Err(MeshError::InvalidScale {
            file: file.to_owned(),
            scale: s,
        })
    }
}

fn finish(
    file: &str,
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    options: &LoadOptions,
) -> Result<(TriangleMesh, RepairReport), MeshError> {
    let mut mesh = TriangleMesh {
        vertices,
        triangles,
    };
    mesh.scale(options.unit_scale);
    let report = if options.repair {
        mesh.check_basic(file, options)?;
        let report = mesh.repair(file, options)?;
        // Dropping unused vertices can shrink the size, and closing holes adds vertices.
        mesh.check_basic(file, options)?;
        mesh.check_watertight(file, options)?;
        report
    } else {
        mesh.validate(file, options)?;
        // Only a closed surface has a meaningful sign; inside-out exports are common.
        if mesh.is_watertight() {
            mesh.orient_outward();
        }
        mesh.inspect()
    };
    Ok((mesh, report))
}

impl TriangleMesh {
    /// The mesh as Wavefront OBJ text (full precision, 1-based indices).
    pub fn to_obj_string(&self) -> String {
        let mut s = String::with_capacity(self.vertices.len() * 40 + self.triangles.len() * 20);
        s.push_str("# TriGrasp mesh\n");
        for v in &self.vertices {
            s.push_str(&format!("v {:?} {:?} {:?}\n", v.x, v.y, v.z));
        }
        for t in &self.triangles {
            s.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
        }
        s
    }

    /// The mesh as ASCII PLY text (full precision doubles, triangles as `vertex_indices`).
    pub fn to_ascii_ply(&self) -> String {
        let mut s = self.ply_header("ascii");
        for v in &self.vertices {
            s.push_str(&format!("{:?} {:?} {:?}\n", v.x, v.y, v.z));
        }
        for t in &self.triangles {
            s.push_str(&format!("3 {} {} {}\n", t[0], t[1], t[2]));
        }
        s
    }

    /// The mesh as binary PLY bytes (doubles, so exact), little- or big-endian.
    pub fn to_binary_ply(&self, big_endian: bool) -> Vec<u8> {
        let format = if big_endian {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut out = self.ply_header(format).into_bytes();
        let f64_bytes = |v: f64| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let u32_bytes = |v: u32| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        for v in &self.vertices {
            for c in [v.x, v.y, v.z] {
                out.extend_from_slice(&f64_bytes(c));
            }
        }
        for t in &self.triangles {
            out.push(3);
            for &i in t {
                out.extend_from_slice(&u32_bytes(i));
            }
        }
        out
    }

    fn ply_header(&self, format: &str) -> String {
        format!(
            "ply\nformat {format} 1.0\ncomment TriGrasp mesh\nelement vertex {}\n\
             property double x\nproperty double y\nproperty double z\nelement face {}\n\
             property list uchar uint vertex_indices\nend_header\n",
            self.vertices.len(),
            self.triangles.len()
        )
    }

    /// The mesh as binary STL bytes (coordinates rounded to f32, as the format stores them).
    pub fn to_binary_stl(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(84 + 50 * self.triangles.len());
        let mut header = [b' '; 80];
        header[..13].copy_from_slice(b"TriGrasp mesh");
        out.extend_from_slice(&header);
        out.extend_from_slice(&(self.triangles.len() as u32).to_le_bytes());
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| {
                self.vertices
                    .get(i as usize)
                    .copied()
                    .unwrap_or_else(Point3::origin)
            });
            let n = (b - a)
                .cross(&(c - a))
                .try_normalize(0.0)
                .unwrap_or_default();
            for v in [n.x, n.y, n.z, a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y, c.z] {
                out.extend_from_slice(&(v as f32).to_le_bytes());
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn obj_text_round_trips_exactly() {
        let m = TriangleMesh::cuboid(Vector3::new(0.1, 0.05, 0.02));
        let back = parse_obj(
            "mem.obj",
            m.to_obj_string().as_bytes(),
            &LoadOptions::default(),
        )
        .unwrap();
        assert_eq!(back.triangles.len(), 12);
        assert!((back.signed_volume() - m.signed_volume()).abs() < 1e-18);
    }

    #[test]
    fn obj_errors_carry_the_line() {
        let text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 nan\nf 1 2 3\n";
        let e = parse_obj("a.obj", text, &LoadOptions::default()).unwrap_err();
        assert!(
            matches!(e, MeshError::NonFiniteVertex { line: Some(4), .. }),
            "{e}"
        );
        assert!(e.to_string().starts_with("a.obj: line 4:"), "{e}");
        let text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n";
        let e = parse_obj("a.obj", text, &LoadOptions::default()).unwrap_err();
        assert!(matches!(e, MeshError::Parse { line: Some(4), .. }), "{e}");
        let text = b"v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n";
        let e = parse_obj("a.obj", text, &LoadOptions::default()).unwrap_err();
        assert!(matches!(e, MeshError::Parse { line: Some(2), .. }), "{e}");
    }

    #[test]
    fn binary_stl_with_a_solid_header_is_read_as_binary() {
        let m = TriangleMesh::cuboid(Vector3::new(0.1, 0.05, 0.02));
        let mut bytes = m.to_binary_stl();
        bytes[..6].copy_from_slice(b"solid ");
        let back = parse_stl("b.stl", &bytes, &LoadOptions::default()).unwrap();
        assert_eq!(back.vertices.len(), 8);
        assert!(back.is_watertight());
    }
}
