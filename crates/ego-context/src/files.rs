//! Atomic file writes, shared by the benchmark's reports and the dataset
//! builders: the bytes go to a temporary file beside the target (named
//! `.<random><TEMP_SUFFIX>`) that `tempfile` persists over it with a rename,
//! so a reader or a resumed build never sees half a file.

use std::io::Write;
use std::path::Path;

/// The suffix of the temporary files [`write_atomic`] makes; a build killed
/// midway leaves them behind, and they are safe to remove.
pub const TEMP_SUFFIX: &str = ".egoactor-tmp";

/// Writes `bytes` to `path` atomically (its folder must exist).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".")
        .suffix(TEMP_SUFFIX)
        .tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_data()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
