//! Compact encoding of the sparse weight table inside the JSON policy file: for each
//! non-zero weight in index order, the gap to the previous index as a LEB128 varint, then the
//! weight as f32 little endian; the byte string in standard base64 (RFC 4648, padded).
//! About 7 characters per weight instead of ~20 as JSON numbers.

const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard padded base64 of `bytes`.
pub(crate) fn base64_encode(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(char::from(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Decodes standard padded base64; `None` on any invalid character or length.
pub(crate) fn base64_decode(text: &str) -> Option<Vec<u8>> {
    let bytes = text.as_bytes();
    if !bytes.len().is_multiple_of(4) {
        return None;
    }
    let value = |c: u8| ALPHABET.iter().position(|a| *a == c).map(|p| p as u32);
    let mut out = Vec::with_capacity(bytes.len() / 4 * 3);
    for (i, quad) in bytes.chunks(4).enumerate() {
        let last = i + 1 == bytes.len() / 4;
        let pad = quad.iter().rev().take_while(|c| **c == b'=').count();
        if pad > 2 || (pad > 0 && !last) {
            return None;
        }
        let mut n = 0u32;
        for c in &quad[..4 - pad] {
            n = (n << 6) | value(*c)?;
        }
        n <<= 6 * pad as u32;
        let three = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&three[..3 - pad]);
    }
    Some(out)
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

/// Rebuilds a dense table of `len` weights from [`encode_sparse`] bytes holding `count`
/// entries; the error says what is wrong.
pub(crate) fn decode_sparse(bytes: &[u8], len: usize, count: usize) -> Result<Vec<f32>, String> {
    let mut weights = vec![0.0f32; len];
    let mut pos = 0usize;
    let mut index = 0usize;
    for k in 0..count {
        let mut gap = 0u64;
        let mut shift = 0;
        loop {
            let byte = *bytes
                .get(pos)
                .ok_or_else(|| format!("weight data ends inside entry {k} of {count}"))?;
            pos += 1;
            if shift > 56 {
                return Err(format!("index gap of entry {k} too long"));
            }
            gap |= u64::from(byte & 0x7f) << shift;
            shift += 7;
            if byte & 0x80 == 0 {
                break;
            }
        }
        index = index
            .checked_add(usize::try_from(gap).map_err(|_| "index gap overflows".to_owned())?)
            .ok_or_else(|| "index overflows".to_owned())?;
        let raw = bytes
            .get(pos..pos + 4)
            .ok_or_else(|| format!("weight data ends inside entry {k} of {count}"))?;
        pos += 4;
        let w = f32::from_le_bytes([raw[0], raw[1], raw[2], raw[3]]);
        if !w.is_finite() {
            return Err(format!("weight {index} is not finite"));
        }
        *weights
            .get_mut(index)
            .ok_or_else(|| format!("weight index {index} out of range (table of {len})"))? = w;
    }
    if pos != bytes.len() {
        return Err(format!("{} bytes after the last weight", bytes.len() - pos));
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
        assert!(decode_sparse(&bytes[..bytes.len() - 1], w.len(), n).is_err());
        assert!(
            decode_sparse(&bytes, 1000, n)
                .unwrap_err()
                .contains("out of range")
        );
    }
}
