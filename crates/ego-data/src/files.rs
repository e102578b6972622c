//! Atomic writes (temp file + rename) and clean-up of temp files a killed
//! build left behind.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// `root` joined with `name`, a path an input file gives: relative, and inside `root`
/// by its components (no root, drive or `..`), so a downloaded annotation file cannot
/// pull files from elsewhere on the disk into a dataset. `Err` says why not.
pub(crate) fn inside(root: &Path, name: &str) -> std::result::Result<PathBuf, String> {
    relative_inside(name)?;
    Ok(root.join(name))
}

/// Whether `name` is one plain file or folder name (no separator, `.` or `..`).
pub(crate) fn one_name(name: &str) -> std::result::Result<(), String> {
    let mut parts = Path::new(name).components();
    match (parts.next(), parts.next()) {
        (Some(std::path::Component::Normal(_)), None) => Ok(()),
        _ => Err(format!("{name:?} is not one plain folder name")),
    }
}

/// Whether `name` is a relative path that stays in its folder: not empty, and only
/// plain names and `.` as components. `Err` says why not.
pub(crate) fn relative_inside(name: &str) -> std::result::Result<(), String> {
    use std::path::Component;
    if name.is_empty() {
        return Err("an empty name".into());
    }
    for c in Path::new(name).components() {
        match c {
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => return Err(format!("{name:?} leaves its folder (`..`)")),
            Component::RootDir | Component::Prefix(_) => {
                return Err(format!(
                    "{name:?} is absolute; names are relative to their folder"
                ));
            }
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically (`ego_context::write_atomic`, the
/// workspace's one), making its folder first, so a reader (or a resumed build)
/// never sees half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).map_err(|e| Error::io("create folder", dir, e))?;
    }
    ego_context::write_atomic(path, bytes).map_err(|e| Error::io("write", path, e))
}

/// A file written in pieces that appears whole or not at all: a temp file
/// beside `path` (named like [`write_atomic`]'s, so a resumed build removes a
/// stale one), renamed over `path` by [`AtomicFile::commit`]. Dropped without
/// a commit (an error midway), the temp file is removed and `path` is untouched.
pub(crate) struct AtomicFile {
    path: PathBuf,
    inner: std::io::BufWriter<tempfile::NamedTempFile>,
}

impl AtomicFile {
    /// Starts writing `path` (its folder must exist).
    pub(crate) fn create(path: &Path) -> Result<AtomicFile> {
        let tmp = ego_context::temp_file_beside(path).map_err(|e| {
            let dir = match path.parent() {
                Some(d) if !d.as_os_str().is_empty() => d,
                _ => Path::new("."),
            };
            Error::io("create a temp file in", dir, e)
        })?;
        Ok(AtomicFile {
            path: path.to_path_buf(),
            inner: std::io::BufWriter::with_capacity(1 << 16, tmp),
        })
    }

    /// Appends `bytes`.
    pub(crate) fn write(&mut self, bytes: &[u8]) -> Result<()> {
        std::io::Write::write_all(&mut self.inner, bytes)
            .map_err(|e| Error::io("write", &self.path, e))
    }

    /// Flushes, syncs and renames the temp file over the path.
    pub(crate) fn commit(self) -> Result<()> {
        let path = self.path;
        let tmp = self
            .inner
            .into_inner()
            .map_err(|e| Error::io("write", &path, e.into_error()))?;
        tmp.as_file()
            .sync_data()
            .map_err(|e| Error::io("write", &path, e))?;
        tmp.persist(&path)
            .map_err(|e| Error::io("rename a temp file to", &path, e.error))?;
        Ok(())
    }
}

/// The SHA-256 of `bytes`, lowercase hex (what a shard's `sha256` holds;
/// `sha256sum FILE` prints the same).
pub(crate) fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest as _;
    use std::fmt::Write as _;
    let digest = sha2::Sha256::digest(bytes);
    let mut hex = String::with_capacity(64);
    for b in digest {
        let _ = write!(hex, "{b:02x}");
    }
    hex
}

/// Removes the temp files of [`write_atomic`] under `dir` (a build killed
/// midway leaves at most one per writer thread). Returns how many.
pub(crate) fn remove_stale_temps(dir: &Path) -> Result<usize> {
    let mut removed = 0;
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(0);
    };
    for entry in entries {
        let entry = entry.map_err(|e| Error::io("list", dir, e))?;
        let path = entry.path();
        let kind = entry.file_type().map_err(|e| Error::io("stat", &path, e))?;
        if kind.is_dir() {
            removed += remove_stale_temps(&path)?;
        } else if path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().ends_with(ego_context::TEMP_SUFFIX))
        {
            std::fs::remove_file(&path).map_err(|e| Error::io("remove", &path, e))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// Reads a file to a string, naming it on failure.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io("read", path, e))
}

/// The most a `.gz` input may decompress to, bytes (one gibibyte: VLN-CE's largest
/// split, R2R train, is about 30 MB of JSON). A gzip bomb stops here.
pub const MAX_GUNZIPPED: u64 = 1 << 30;

/// Reads JSON, gunzipping when the file name ends in `.gz` (at most
/// [`MAX_GUNZIPPED`] bytes).
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    read_json_limited(path, MAX_GUNZIPPED)
}

fn read_json_limited<T: serde::de::DeserializeOwned>(path: &Path, limit: u64) -> Result<T> {
    let bytes = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    let text = if path.extension().is_some_and(|e| e == "gz") {
        let mut s = String::new();
        let mut gz = std::io::Read::take(flate2::read::GzDecoder::new(&bytes[..]), limit + 1);
        std::io::Read::read_to_string(&mut gz, &mut s).map_err(|e| Error::io("gunzip", path, e))?;
        if s.len() as u64 > limit {
            return Err(Error::input(
                path,
                format!("decompresses to more than {limit} bytes (the limit for .gz inputs)"),
            ));
        }
        s
    } else {
        String::from_utf8(bytes).map_err(|_| Error::input(path, "not UTF-8 text"))?
    };
    serde_json::from_str(&text).map_err(|source| Error::Json {
        path: path.into(),
        cause: source,
    })
}

/// The image files of a folder (jpg, jpeg, png), in name order, by the numbers in
/// the names: see [`NameKey`]. Plain byte order put `10.jpg` before `2.jpg`, and so
/// the wrong image beside each pose or step.
pub(crate) fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io("list", dir, e))?;
    let mut out = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| Error::io("list", dir, e))?.path();
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        if matches!(ext.as_deref(), Some("jpg" | "jpeg" | "png")) && path.is_file() {
            out.push(path);
        }
    }
    sort_by_name(&mut out);
    Ok(out)
}

/// How [`list_images`] orders frames, as the manifests of the builders that use it
/// record it (`frame_order`): a build begun under plain byte order is not resumed or
/// merged with one under this.
pub(crate) const FRAME_ORDER: &str = "numbers-by-value";

/// Sorts as [`list_images`] lists: by [`NameKey`], equal keys (`01.png`, `1.png`)
/// by the paths' bytes.
fn sort_by_name(paths: &mut [PathBuf]) {
    paths.sort_by_cached_key(|p| (NameKey::of(p), p.clone()));
}

/// A file name as runs of text and numbers, ordered run by run: a number by its
/// value (`2` before `10`, leading zeros aside), a decimal fraction after it as a
/// fraction (`1.25` before `1.5`, `0.30000000000000004` before `0.4`), so frame
/// numbers and time stamps sort as they count, padded or not; text by its bytes.
/// Computed from the name lossily as UTF-8, so every pair compares the same way.
#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
struct NameKey(Vec<NameRun>);

#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
enum NameRun {
    /// Digits without leading zeros, by their count first; the fraction's digits
    /// without trailing zeros, compared as text.
    Number {
        digits: usize,
        integer: String,
        fraction: String,
    },
    Text(String),
}

impl NameKey {
    fn of(path: &Path) -> NameKey {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut runs = Vec::new();
        let mut rest = name.as_str();
        while !rest.is_empty() {
            let digits = rest.len() - rest.trim_start_matches(|c: char| c.is_ascii_digit()).len();
            if digits == 0 {
                let text =
                    rest.len() - rest.trim_start_matches(|c: char| !c.is_ascii_digit()).len();
                runs.push(NameRun::Text(rest[..text].to_string()));
                rest = &rest[text..];
                continue;
            }
            let integer = rest[..digits].trim_start_matches('0').to_string();
            rest = &rest[digits..];
            // `.` then digits: a fraction (the `.` of `5.png` is text)
            let after_dot = rest.strip_prefix('.').unwrap_or("");
            let frac = after_dot.len()
                - after_dot
                    .trim_start_matches(|c: char| c.is_ascii_digit())
                    .len();
            let fraction = if rest.starts_with('.') && frac > 0 {
                let f = after_dot[..frac].trim_end_matches('0').to_string();
                rest = &after_dot[frac..];
                f
            } else {
                String::new()
            };
            runs.push(NameRun::Number {
                digits: integer.len(),
                integer,
                fraction,
            });
        }
        NameKey(runs)
    }
}

/// A unit name safe as a folder name: ASCII letters, digits, `-` and `_`
/// kept, everything else `_`.
pub(crate) fn unit_id(raw: &str) -> String {
    raw.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_name_from_an_input_file_stays_inside_its_folder() {
        let root = Path::new("/data/tum");
        assert_eq!(
            inside(root, "rgb/1.png").unwrap(),
            Path::new("/data/tum/rgb/1.png")
        );
        assert!(inside(root, "./rgb/1.png").is_ok());
        for (name, why) in [
            ("../x.png", "leaves its folder"),
            ("rgb/../../x.png", "leaves its folder"),
            ("/etc/hostname", "is absolute"),
            ("", "empty"),
        ] {
            let e = inside(root, name).unwrap_err();
            assert!(e.contains(why), "{name:?}: {e}");
        }
    }

    #[test]
    fn a_gzip_bomb_stops_at_the_limit() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bomb.json.gz");
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        std::io::Write::write_all(&mut gz, &vec![b' '; 4 << 20]).unwrap();
        std::fs::write(&p, gz.finish().unwrap()).unwrap();
        let e = read_json_limited::<serde_json::Value>(&p, 1 << 20)
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than 1048576 bytes"), "{e}");
        assert!(e.contains("bomb.json.gz"), "{e}");
    }

    #[test]
    fn regression_images_are_listed_by_the_numbers_in_their_names() {
        // Byte order listed `10.jpg` before `2.jpg`: the wrong frame beside each pose.
        let sorted = |names: &[&str]| {
            let mut p: Vec<PathBuf> = names.iter().map(PathBuf::from).collect();
            sort_by_name(&mut p);
            p.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            sorted(&["10.jpg", "2.jpg", "1.jpg"]),
            ["1.jpg", "2.jpg", "10.jpg"]
        );
        // time stamps by value, whatever their decimals, with a stray name beside them
        assert_eq!(
            sorted(&[
                "1305031102.25.png",
                "thumb.jpg",
                "1305031102.2.png",
                "999999999.9.png"
            ]),
            [
                "999999999.9.png",
                "1305031102.2.png",
                "1305031102.25.png",
                "thumb.jpg"
            ]
        );
        assert_eq!(
            sorted(&[
                "f_0.4.png",
                "f_0.30000000000000004.png",
                "f_1.5.jpg",
                "f_1.25.jpg"
            ]),
            [
                "f_0.30000000000000004.png",
                "f_0.4.png",
                "f_1.25.jpg",
                "f_1.5.jpg"
            ]
        );
        // names with words: digit runs by value
        assert_eq!(
            sorted(&["f/frame10.jpg", "f/frame9.jpg", "f/frame0010b.jpg"]),
            ["f/frame9.jpg", "f/frame10.jpg", "f/frame0010b.jpg"]
        );
        // padded names keep the order they always had; equal values go by bytes
        assert_eq!(
            sorted(&["00010.jpg", "00002.jpg", "2.jpg"]),
            ["00002.jpg", "2.jpg", "00010.jpg"]
        );
    }

    #[test]
    fn a_name_that_is_not_utf8_sorts_without_breaking_the_order() {
        // A comparator that switched rules per pair could cycle (and `sort_by` may
        // panic on that); a key per name cannot.
        use std::os::unix::ffi::OsStrExt as _;
        let odd = PathBuf::from(std::ffi::OsStr::from_bytes(b"f5\xff.jpg"));
        let mut p = vec![
            PathBuf::from("f10.jpg"),
            odd.clone(),
            PathBuf::from("f9.jpg"),
        ];
        sort_by_name(&mut p);
        assert_eq!(p, [odd, PathBuf::from("f9.jpg"), PathBuf::from("f10.jpg")]);
    }

    #[test]
    fn sha256_is_the_standard_digest() {
        // `printf abc | sha256sum`
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn an_atomic_file_appears_only_on_commit() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.jsonl");
        std::fs::write(&p, b"old").unwrap();
        let mut f = AtomicFile::create(&p).unwrap();
        f.write(b"new ").unwrap();
        drop(f);
        assert_eq!(std::fs::read(&p).unwrap(), b"old", "dropped: untouched");
        let mut f = AtomicFile::create(&p).unwrap();
        f.write(b"new ").unwrap();
        f.write(b"bytes").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new bytes");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temp left"
        );
    }

    #[test]
    fn atomic_write_leaves_no_temp_and_stale_temps_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/b.json");
        write_atomic(&p, b"{}").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"{}");
        assert_eq!(remove_stale_temps(dir.path()).unwrap(), 0);
        let tmp = dir
            .path()
            .join(format!("a/.b.json.x1y2z3{}", ego_context::TEMP_SUFFIX));
        std::fs::write(&tmp, b"half").unwrap();
        assert_eq!(remove_stale_temps(dir.path()).unwrap(), 1);
        assert!(!tmp.exists());
    }
}
