//! Reading an input file with a bound on what it may cost: a directory, a device that never
//! ends (`/dev/zero`), a file of a gigabyte where kilobytes are expected, or bytes that are
//! not UTF-8 are each refused with one line, after reading at most the cap and one byte.

use std::io::Read;
use std::path::Path;

/// Why a file was not read; the text names neither the file nor its role (the caller does).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReadCapError {
    /// Opening or reading failed (missing, no permission, …).
    #[error("{0}")]
    Io(String),
    /// The path is a directory.
    #[error("is a directory, not a file")]
    Directory,
    /// More than `cap` bytes.
    #[error("larger than {cap} bytes: not a file of this kind")]
    TooLarge {
        /// The cap [bytes].
        cap: u64,
    },
    /// Not UTF-8 text.
    #[error("not UTF-8 text (byte {0})")]
    NotUtf8(usize),
}

/// The bytes of `path`, at most `cap` of them.
pub fn read_bytes_capped(path: &Path, cap: u64) -> Result<Vec<u8>, ReadCapError> {
    if path.is_dir() {
        return Err(ReadCapError::Directory);
    }
    let file = std::fs::File::open(path).map_err(|e| ReadCapError::Io(e.to_string()))?;
    let mut bytes = Vec::new();
    file.take(cap.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| ReadCapError::Io(e.to_string()))?;
    if bytes.len() as u64 > cap {
        return Err(ReadCapError::TooLarge { cap });
    }
    Ok(bytes)
}

/// The text of `path`, at most `cap` bytes of UTF-8.
pub fn read_text_capped(path: &Path, cap: u64) -> Result<String, ReadCapError> {
    String::from_utf8(read_bytes_capped(path, cap)?)
        .map_err(|e| ReadCapError::NotUtf8(e.utf8_error().valid_up_to()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_device_a_directory_and_binary_are_refused() {
        let cap = 1 << 20;
        assert_eq!(
            read_text_capped(Path::new("/dev/zero"), cap),
            Err(ReadCapError::TooLarge { cap })
        );
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            read_text_capped(dir.path(), cap),
            Err(ReadCapError::Directory)
        );
        let f = dir.path().join("bin");
        std::fs::write(&f, b"ab\xff\xfe").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(read_text_capped(&f, cap), Err(ReadCapError::NotUtf8(2)));
        std::fs::write(&f, b"x: 1\n").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(read_text_capped(&f, cap).as_deref(), Ok("x: 1\n"));
        assert!(matches!(
            read_text_capped(&dir.path().join("missing"), cap),
            Err(ReadCapError::Io(_))
        ));
    }
}
