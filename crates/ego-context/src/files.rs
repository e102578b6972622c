//! Atomic file writes, shared by the benchmark's reports and the dataset
//! builders: the bytes go to a temporary file beside the target (named
//! `.<random><TEMP_SUFFIX>`) that `tempfile` persists over it with a rename,
//! so a reader or a resumed build never sees half a file.

use std::io::Write;
use std::path::Path;

/// The suffix of the temporary files [`write_atomic`] makes; a build killed
/// midway leaves them behind, and they are safe to remove.
pub const TEMP_SUFFIX: &str = ".egoactor-tmp";

/// Largest image file a sample may name (a 40-megapixel PNG at its worst is about
/// 160 MB).
pub(crate) const MAX_IMAGE_FILE_BYTES: u64 = 256 << 20;
/// Largest sample or template file (a sample of 13 `data:` URL images is a few MB).
pub(crate) const MAX_TEXT_FILE_BYTES: u64 = 64 << 20;

/// The bytes of the regular file at `path`, if there are at most `limit`: a sample
/// naming `/dev/zero` would otherwise be read for ever, and opening a FIFO waits for
/// a writer (so the kind is checked before the file is opened).
pub(crate) fn read_at_most(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    use std::io::{Error, ErrorKind, Read};
    if !std::fs::metadata(path)?.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(Error::new(
            ErrorKind::InvalidData,
            format!("larger than {limit} bytes"),
        ));
    }
    Ok(bytes)
}

/// [`read_at_most`] as UTF-8 text.
pub(crate) fn read_text_at_most(path: &Path, limit: u64) -> std::io::Result<String> {
    String::from_utf8(read_at_most(path, limit)?)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e.utf8_error()))
}

/// A temporary file beside `path` (its folder must exist), named for
/// [`TEMP_SUFFIX`], to be persisted over `path`. It is created with the
/// permissions an ordinary file gets (0666 less the umask on Unix), not
/// `tempfile`'s private 0600, so a report or dataset stays readable to the
/// people and servers it is for.
pub fn temp_file_beside(path: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".").suffix(TEMP_SUFFIX);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    builder.tempfile_in(dir)
}

/// Writes `bytes` to `path` atomically (its folder must exist).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = temp_file_beside(path)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_data()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    #[test]
    fn the_file_gets_ordinary_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("report.md");
        write_atomic(&p, b"x").unwrap();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        // Read and write for the owner, as an ordinary file; readable to others
        // unless the umask forbids it (it cannot add bits beyond 0666).
        assert_eq!(mode & 0o600, 0o600, "{mode:o}");
        assert_eq!(mode & 0o111, 0, "{mode:o}");
        let umask_allows_others = {
            let probe = dir.path().join("probe");
            std::fs::write(&probe, b"").unwrap();
            std::fs::metadata(&probe).unwrap().permissions().mode() & 0o777
        };
        assert_eq!(mode, umask_allows_others, "the mode std::fs::write gives");
    }

    #[test]
    fn replaces_the_file_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("report.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["report.json"]);
        let e = write_atomic(&dir.path().join("missing/x.json"), b"x").unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
    }
}
