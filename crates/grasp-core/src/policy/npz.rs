//! A reader of numpy `.npz` files: a zip archive of `.npy` arrays (numpy's format
//! specification, versions 1.0 to 3.0). Only what weight files need: little-endian `f4`/`f8`
//! and integer arrays in C order, read into `f32`. Nothing is executed and nothing is
//! unpickled; every length in a header is checked against the data before allocation.

use std::collections::BTreeMap;
use std::io::{Read, Seek};
use std::path::Path;

use super::PolicyError;
use crate::bounded_read::{self, ReadError};

/// Largest array accepted, elements (a weight file is kilobytes to a few megabytes; the cap
/// keeps a hostile header from asking for gigabytes).
pub const MAX_ELEMENTS: usize = 1 << 26;

/// Largest `.npy` member, bytes (the cap on the decompressed size of one entry).
const MAX_MEMBER_BYTES: u64 = (MAX_ELEMENTS as u64) * 8 + 65_536;

/// One array: shape and values in C order.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    /// Shape (empty for a scalar).
    pub shape: Vec<usize>,
    /// Values, converted to `f32`.
    pub data: Vec<f32>,
}

/// Element types accepted.
#[derive(Debug, Clone, Copy)]
enum Dtype {
    F4,
    F8,
    I1,
    I4,
    I8,
    U1,
    Bool,
}

impl Dtype {
    fn parse(descr: &str) -> Option<Self> {
        Some(match descr {
            "<f4" => Dtype::F4,
            "<f8" => Dtype::F8,
            "|i1" => Dtype::I1,
            "<i4" => Dtype::I4,
            "<i8" => Dtype::I8,
            "|u1" => Dtype::U1,
            "|b1" => Dtype::Bool,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Dtype::I1 | Dtype::U1 | Dtype::Bool => 1,
            Dtype::F4 | Dtype::I4 => 4,
            Dtype::F8 | Dtype::I8 => 8,
        }
    }

    fn read(self, b: &[u8]) -> f32 {
        // `b` has exactly `size()` bytes (chunks_exact).
        let a4 = |b: &[u8]| [b[0], b[1], b[2], b[3]];
        let a8 = |b: &[u8]| [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
        match self {
            Dtype::F4 => f32::from_le_bytes(a4(b)),
            Dtype::F8 => f64::from_le_bytes(a8(b)) as f32,
            Dtype::I1 => f32::from(b[0] as i8),
            Dtype::U1 | Dtype::Bool => f32::from(b[0]),
            Dtype::I4 => i32::from_le_bytes(a4(b)) as f32,
            Dtype::I8 => i64::from_le_bytes(a8(b)) as f32,
        }
    }
}

/// Most members accepted in one archive (a weight file has a few dozen arrays; the cap bounds
/// the work a hostile central directory can ask for).
pub const MAX_MEMBERS: usize = 4096;

/// Most decompressed bytes accepted over all members of one archive, so that many members
/// each under [`MAX_ELEMENTS`] cannot add up to an unbounded allocation.
const MAX_TOTAL_BYTES: u64 = 2 * MAX_MEMBER_BYTES;

/// Largest archive opened, bytes: every member at its cap and stored uncompressed, plus room
/// for the zip headers of [`MAX_MEMBERS`] members.
pub const MAX_FILE_BYTES: u64 = MAX_TOTAL_BYTES + (16 << 20);

/// Reads every array of the `.npz` file at `path`, keyed by name (the member name without
/// `.npy`).
///
/// Only a regular file of at most [`MAX_FILE_BYTES`] is opened (a FIFO or a device is refused
/// unread); what is read from it is bounded by the member caps.
pub fn read_npz(path: &Path) -> Result<BTreeMap<String, Array>, PolicyError> {
    let file_name = path.display().to_string();
    let (file, _) = bounded_read::open_regular(path, MAX_FILE_BYTES).map_err(|e| match e {
        ReadError::Io(source) => PolicyError::Io {
            path: file_name.clone(),
            source,
        },
        ReadError::NotRegular(kind) => PolicyError::NotRegularFile {
            path: file_name.clone(),
            kind,
        },
        ReadError::TooLarge { bytes, limit } => PolicyError::TooLarge {
            path: file_name.clone(),
            bytes,
            limit,
        },
    })?;
    read_npz_from(std::io::BufReader::new(file), file_name)
}

/// Reads every array of an `.npz` archive held in memory; `label` names it in errors.
pub fn read_npz_bytes(
    bytes: &[u8],
    label: impl Into<String>,
) -> Result<BTreeMap<String, Array>, PolicyError> {
    read_npz_from(std::io::Cursor::new(bytes), label.into())
}

fn read_npz_from<R: Read + Seek>(
    reader: R,
    file_name: String,
) -> Result<BTreeMap<String, Array>, PolicyError> {
    let zip_error = |reason: String| PolicyError::Zip {
        path: file_name.clone(),
        reason,
    };
    let mut archive = zip::ZipArchive::new(reader).map_err(|e| zip_error(e.to_string()))?;
    if archive.len() > MAX_MEMBERS {
        return Err(zip_error(format!(
            "{} members; at most {MAX_MEMBERS}",
            archive.len()
        )));
    }
    let mut arrays = BTreeMap::new();
    let mut total = 0u64;
    for i in 0..archive.len() {
        let mut member = archive
            .by_index(i)
            .map_err(|e| zip_error(format!("member {i}: {e}")))?;
        let member_name = member
            .name()
            .map_err(|e| zip_error(format!("member {i}: {e}")))?
            .to_string();
        let Some(name) = member_name.strip_suffix(".npy") else {
            return Err(zip_error(format!(
                "member {member_name:?} is not a .npy array"
            )));
        };
        if member.size() > MAX_MEMBER_BYTES {
            return Err(PolicyError::Npy {
                path: file_name.clone(),
                array: name.to_string(),
                reason: format!("{} bytes; at most {MAX_MEMBER_BYTES}", member.size()),
            });
        }
        let mut bytes = Vec::new();
        // `take` bounds the read even if the zip directory lies about the size.
        (&mut member)
            .take(MAX_MEMBER_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| zip_error(format!("member {member_name:?}: {e}")))?;
        total += bytes.len() as u64;
        if bytes.len() as u64 > MAX_MEMBER_BYTES || total > MAX_TOTAL_BYTES {
            return Err(PolicyError::Npy {
                path: file_name.clone(),
                array: name.to_string(),
                reason: format!(
                    "decompresses to more than {MAX_MEMBER_BYTES} bytes (or the archive to \
                     more than {MAX_TOTAL_BYTES})"
                ),
            });
        }
        let array = parse_npy(&bytes).map_err(|reason| PolicyError::Npy {
            path: file_name.clone(),
            array: name.to_string(),
            reason,
        })?;
        arrays.insert(name.to_string(), array);
    }
    Ok(arrays)
}

/// Parses one `.npy` member; the error is a reason without the file name.
pub fn parse_npy(bytes: &[u8]) -> Result<Array, String> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not a .npy array (bad magic)".into());
    }
    let major = bytes[6];
    let (header_len, start): (usize, usize) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated header".into());
            }
            let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (n as usize, 12)
        }
        v => return Err(format!("format version {v}; expected 1, 2 or 3")),
    };
    let end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| "truncated header".to_string())?;
    let header = std::str::from_utf8(&bytes[start..end])
        .map_err(|_| "header is not UTF-8 / ASCII".to_string())?;
    let descr = dict_value(header, "descr").ok_or("header has no 'descr'")?;
    let descr = descr.trim().trim_matches(|c| c == '\'' || c == '"');
    let dtype = Dtype::parse(descr).ok_or_else(|| {
        format!("dtype {descr:?}; expected one of <f4 <f8 |i1 <i4 <i8 |u1 |b1 (little-endian)")
    })?;
    let fortran = dict_value(header, "fortran_order").ok_or("header has no 'fortran_order'")?;
    match fortran.trim() {
        "False" => {}
        "True" => return Err("Fortran order; expected C order".into()),
        other => return Err(format!("fortran_order = {other:?}")),
    }
    let shape_text = dict_value(header, "shape").ok_or("header has no 'shape'")?;
    let shape = parse_shape(shape_text)?;
    let count = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .filter(|&c| c <= MAX_ELEMENTS)
        .ok_or_else(|| format!("shape {shape:?} has more than {MAX_ELEMENTS} elements"))?;
    let data = &bytes[end..];
    let need = count * dtype.size();
    if data.len() != need {
        return Err(format!(
            "{} data bytes for shape {shape:?} {descr}; expected {need}",
            data.len()
        ));
    }
    let values = data
        .chunks_exact(dtype.size())
        .map(|b| dtype.read(b))
        .collect();
    Ok(Array {
        shape,
        data: values,
    })
}

/// The text of `key`'s value in the header's Python dict literal (up to the next top-level
/// comma or the closing brace).
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pos = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))?;
    let rest = &header[pos + key.len() + 2..];
    let rest = rest.trim_start().strip_prefix(':')?;
    let mut depth = 0i32;
    for (i, c) in rest.char_indices() {
        match c {
            '(' | '[' => depth += 1,
            ')' | ']' => depth -= 1,
            ',' | '}' if depth == 0 => return Some(&rest[..i]),
            _ => {}
        }
    }
    None
}

fn parse_shape(text: &str) -> Result<Vec<usize>, String> {
    let inner = text
        .trim()
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(|| format!("shape {text:?} is not a tuple"))?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<usize>()
                .map_err(|_| format!("shape entry {t:?} is not a length"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn parses_f4_and_f8() {
        let d: Vec<u8> = [1.5f32, -2.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let a = parse_npy(&npy("<f4", "(2,)", &d)).unwrap();
        assert_eq!(a.shape, vec![2]);
        assert_eq!(a.data, vec![1.5, -2.0]);
        let d: Vec<u8> = [0.25f64; 6].iter().flat_map(|v| v.to_le_bytes()).collect();
        let a = parse_npy(&npy("<f8", "(2, 3)", &d)).unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data.len(), 6);
        let a = parse_npy(&npy("<i8", "()", &7i64.to_le_bytes())).unwrap();
        assert!(a.shape.is_empty());
        assert_eq!(a.data, vec![7.0]);
    }

    #[test]
    fn refuses_hostile_headers() {
        let d = [0u8; 8];
        for (descr, shape, data) in [
            (">f4", "(2,)", &d[..]),
            ("<f4", "(3,)", &d[..]),
            ("<f4", "(99999999999, 99999999999)", &d[..]),
            ("<f4", "(a,)", &d[..]),
            ("O", "(1,)", &d[..]),
        ] {
            assert!(
                parse_npy(&npy(descr, shape, data)).is_err(),
                "{descr} {shape}"
            );
        }
        assert!(parse_npy(b"\x93NUMPY\x01\x00\xff\xff{").is_err());
        assert!(parse_npy(b"garbage").is_err());
        assert!(parse_npy(&[]).is_err());
        let full = npy("<f4", "(2,)", &d);
        for cut in 0..full.len() {
            assert!(parse_npy(&full[..cut]).is_err(), "cut at {cut}");
        }
    }
}
