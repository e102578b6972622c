//! Report files, written atomically (the one `write_atomic`, `ego_context`'s).

use std::path::Path;

use crate::error::{Error, Result};

/// Writes `bytes` to `path` atomically, naming the file on failure.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    ego_context::write_atomic(path, bytes).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}
