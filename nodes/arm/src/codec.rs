//! Compact encoding of the sparse weight table inside the JSON policy file: for each
//! non-zero weight in index order, the gap to the previous index as a LEB128 varint, then the
//! weight as f32 little endian; the byte string in standard base64 (RFC 4648, padded).
//! About 7 characters per weight instead of ~20 as JSON numbers.

use base64::Engine;
use base64::engine::general_purpose::STANDARD;

/// Standard padded base64 of `bytes` (the `base64` crate).
pub(crate) fn base64_encode(bytes: &[u8]) -> String {
    STANDARD.encode(bytes)
}

/// Decodes standard padded base64; `None` on any invalid character, length or padding.
pub(crate) fn base64_decode(text: &str) -> Option<Vec<u8>> {
    STANDARD.decode(text).ok()
}

/// The byte string of the non-zero entries of `weights`, and their count.
pub(crate) fn encode_sparse(weights: &[f32]) -> (Vec<u8>, usize) {
    let mut out = Vec::new();
    let mut prev = 0usize;
    let mut count = 0;
    for (i, w) in weights.iter().enumerate() {
        if *w == 0.0 {
            continue;
        }
        let mut gap = (i - prev) as u64;
        loop {
            let byte = (gap & 0x7f) as u8;
            gap >>= 7;
            if gap == 0 {
                out.push(byte);
                break;
            }
            out.push(byte | 0x80);
        }
        out.extend_from_slice(&w.to_le_bytes());
        prev = i;
        count += 1;
    }
    (out, count)
}

/// Why [`encode_sparse`] bytes do not decode into the table they claim to fill.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub(crate) enum CodecError {
    /// The bytes stop before entry `entry` (of `count`) is complete.
    #[error("weight data ends inside entry {entry} of {count}")]
    Truncated {
        /// The entry being read, from 0.
        entry: usize,
        /// The entries the file claims.
        count: usize,
    },
    /// An index gap varint longer than a u64 holds.
    #[error("index gap of entry {0} too long")]
    GapTooLong(usize),
    /// An index gap that does not fit a `usize`.
    #[error("index gap overflows")]
    GapOverflow,
    /// The running index passes `usize::MAX`.
    #[error("index overflows")]
    IndexOverflow,
    /// A weight that is NaN or infinite.
    #[error("weight {0} is not finite")]
    NotFinite(usize),
    /// An index at or beyond the table's length.
    #[error("weight index {index} out of range (table of {len})")]
    OutOfRange {
        /// The decoded index.
        index: usize,
        /// The table's length.
        len: usize,
    },
    /// Bytes left over after the last entry.
    #[error("{0} bytes after the last weight")]
    TrailingBytes(usize),
}

/// Rebuilds a dense table of `len` weights from [`encode_sparse`] bytes holding `count`
/// entries; the error says what is wrong.
pub(crate) fn decode_sparse(
    bytes: &[u8],
    len: usize,
    count: usize,
) -> Result<Vec<f32>, CodecError> {
    let mut weights = vec![0.0f32; len];
    let mut pos = 0usize;
    let mut index = 0usize;
    for k in 0..count {
        let mut gap = 0u64;
        let mut shift = 0;
        loop {
            let byte = *bytes
                .get(pos)
                .ok_or(CodecError::Truncated { entry: k, count })?;
            pos += 1;
            if shift > 56 {
                return Err(CodecError::GapTooLong(k));
            }
            gap |= u64::from(byte & 0x7f) << shift;
            shift += 7;
            if byte & 0x80 == 0 {
                break;
            }
        }
        index = index
            .checked_add(usize::try_from(gap).map_err(|_| CodecError::GapOverflow)?)
            .ok_or(CodecError::IndexOverflow)?;
        let raw = bytes
            .get(pos..pos + 4)
            .ok_or(CodecError::Truncated { entry: k, count })?;
        pos += 4;
        let w = f32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]);
        if !w.is_finite() {
            return Err(CodecError::NotFinite(index));
        }
        *weights
            .get_mut(index)
            .ok_or(CodecError::OutOfRange { index, len })? = w;
    }
    if pos != bytes.len() {
        return Err(CodecError::TrailingBytes(bytes.len() - pos));
    }
    Ok(weights)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64_encode(plain.as_bytes()), coded);
            assert_eq!(base64_decode(coded).unwrap(), plain.as_bytes());
        }
        assert!(base64_decode("Zm9").is_none());
        assert!(base64_decode("Zm=v").is_none());
        assert!(base64_decode("Zm9v!A==").is_none());
    }

    #[test]
    fn sparse_round_trip_and_truncation() {
        let mut w = vec![0.0f32; 100_000];
        w[0] = 1.5;
        w[1] = -2.0;
        w[300] = 1e-7;
        w[99_999] = 42.0;
        let (bytes, n) = encode_sparse(&w);
        assert_eq!(n, 4);
        assert_eq!(decode_sparse(&bytes, w.len(), n).unwrap(), w);
        // the last entry is a 3-byte gap (99_699 < 2^21) + 4 weight bytes: one byte short cuts
        // its weight
        let cut = decode_sparse(&bytes[..bytes.len() - 1], w.len(), n).unwrap_err();
        assert_eq!(cut, CodecError::Truncated { entry: 3, count: 4 });
        assert_eq!(cut.to_string(), "weight data ends inside entry 3 of 4");
        let short = decode_sparse(&bytes, 1000, n).unwrap_err();
        assert_eq!(
            short.to_string(),
            "weight index 99999 out of range (table of 1000)"
        );
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(
            decode_sparse(&long, w.len(), n).unwrap_err().to_string(),
            "1 bytes after the last weight"
        );
    }
}
