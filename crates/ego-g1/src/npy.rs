//! The `.npy` array format (version 1.0/2.0, C order), as numpy's `np.save`
//! writes it: enough for GR00T's msgpack arrays.

use crate::error::{Error, Result};

/// An array read from `.npy`: its element type, shape and values as f64.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NpyArray {
    /// numpy's `descr`, e.g. `<f4`.
    pub descr: String,
    /// The shape.
    pub shape: Vec<usize>,
    /// The values, row-major.
    pub data: Vec<f64>,
}

const MAGIC: &[u8] = b"\x93NUMPY";

/// Writes an array: `descr` (`|u1`, `<f4`, `<f8`), `shape`, raw little-endian `data`.
pub(crate) fn write_npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
    let shape_text = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    // Magic (6) + version (2) + length (2) + header + '\n', padded to 64.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

fn field<'a>(header: &'a str, key: &str) -> Result<&'a str> {
    let k = format!("'{key}':");
    let i = header
        .find(&k)
        .ok_or_else(|| Error::Npy(format!("header has no `{key}`: {header}")))?;
    Ok(header[i + k.len()..].trim_start())
}

/// Reads an array of `|u1`, `<i4`, `<i8`, `<f4` or `<f8` in C order.
pub(crate) fn read_npy(bytes: &[u8]) -> Result<NpyArray> {
    if bytes.len() < 10 || !bytes.starts_with(MAGIC) {
        return Err(Error::Npy("not an .npy array (no \\x93NUMPY magic)".into()));
    }
    let (len, start) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(Error::Npy(format!("unsupported .npy version {v}"))),
    };
    let header = bytes
        .get(start..start + len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| Error::Npy("truncated or non-UTF-8 header".into()))?;
    let descr = field(header, "descr")?
        .trim_start_matches('\'')
        .split('\'')
        .next()
        .unwrap_or_default()
        .to_string();
    if field(header, "fortran_order")?.starts_with("True") {
        return Err(Error::Npy("Fortran-order arrays are not supported".into()));
    }
    let bad_shape = || Error::Npy(format!("bad shape in {header}"));
    let shape_text = field(header, "shape")?
        .strip_prefix('(')
        .ok_or_else(bad_shape)?;
    let close = shape_text.find(')').ok_or_else(bad_shape)?;
    let shape = shape_text[..close]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|e| Error::Npy(format!("shape `{s}`: {e}")))
        })
        .collect::<Result<Vec<_>>>()?;
    let raw = &bytes[start + len..];
    let size = match descr.as_str() {
        "|u1" | "<u1" => 1,
        "<i4" | "<f4" => 4,
        "<i8" | "<f8" => 8,
        d => return Err(Error::Npy(format!("unsupported dtype `{d}`"))),
    };
    // Checked: a reply's shape is the peer's to choose (`(2**40, 2**40)` wraps to 0).
    let needed = (shape.iter())
        .try_fold(size, |acc: usize, &d| acc.checked_mul(d))
        .ok_or_else(|| Error::Npy(format!("shape {shape:?} of `{descr}` is too large")))?;
    if raw.len() != needed {
        return Err(Error::Npy(format!(
            "shape {shape:?} of `{descr}` needs {needed} bytes, got {}",
            raw.len()
        )));
    }
    let data = raw
        .chunks_exact(size)
        .map(|c| match descr.as_str() {
            "<i4" => f64::from(i32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            "<f4" => f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            "<i8" => i64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]) as f64,
            "<f8" => f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]),
            _ => f64::from(c[0]),
        })
        .collect();
    Ok(NpyArray { descr, shape, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_alignment() {
        let data: Vec<u8> = [1.5f32, -2.0, 3.25, 0.0, 1.0, 2.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let b = write_npy("<f4", &[2, 3], &data);
        assert_eq!((10 + usize::from(u16::from_le_bytes([b[8], b[9]]))) % 64, 0);
        let a = read_npy(&b).unwrap();
        assert_eq!(a.shape, [2, 3]);
        assert_eq!(a.data, [1.5, -2.0, 3.25, 0.0, 1.0, 2.0]);
        let a = read_npy(&write_npy("|u1", &[4], &[1, 2, 3, 4])).unwrap();
        assert_eq!((a.shape.as_slice(), a.data.len()), (&[4][..], 4));
        assert!(read_npy(b"nope").is_err());
        assert!(read_npy(&write_npy("<f4", &[2, 3], &data[..8])).is_err());
    }

    /// An `.npy` with `header` as its header text and `data` after it.
    fn with_header(header: &str, data: &[u8]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&[1, 0]);
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(data);
        out
    }

    #[test]
    fn regression_a_hostile_shape_is_an_error_not_a_panic() {
        // `'shape': ),` sliced [1..0]; a multi-byte first character sliced inside it;
        // a huge shape overflowed the byte count (a panic in debug, 0 in release).
        let head =
            |shape: &str| format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
        for shape in [
            ")",
            "é)",
            "(",
            "(2, x)",
            "(4294967296, 4294967296, 16)",
            "(18446744073709551615,)",
        ] {
            let e = read_npy(&with_header(&head(shape), &[]))
                .unwrap_err()
                .to_string();
            assert!(e.contains("shape"), "{shape}: {e}");
        }
        // the overflowing product wrapped to 0 bytes: with no data it once passed
        let e = read_npy(&with_header(&head("(4611686018427387904, 4)"), &[]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("too large"), "{e}");
        // a scalar: the empty shape needs one element
        let a = read_npy(&with_header(&head("()"), &1.5f32.to_le_bytes())).unwrap();
        assert_eq!((a.shape.len(), a.data.as_slice()), (0, &[1.5][..]));
    }
}
