//! The one way every process writes a JSON file (run summaries, role
//! statistics, bench reports, the bridge's counters).
//!
//! [`write_json`] writes pretty JSON with a trailing newline. A new or
//! regular file is written atomically: into `<path>.tmp` beside the target,
//! then renamed over it, so a reader (or a crash) never sees half a file.
//! Anything else the user names (`/dev/stdout`, a FIFO, a symlink) is
//! written through in place, never replaced. Every error names the path.

use std::io;
use std::path::{Path, PathBuf};

/// Writes `value` as pretty JSON plus a newline to `path`, atomically
/// (temporary file, then rename) unless `path` exists as something other than
/// a regular file. The error's message names the path; an unencodable value
/// is [`io::ErrorKind::InvalidData`].
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> io::Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| {
        io::Error::new(io::ErrorKind::InvalidData, format!("encoding {}: {e}", path.display()))
    })?;
    text.push('\n');
    let regular_or_new = match std::fs::symlink_metadata(path) {
        Ok(meta) => meta.file_type().is_file(),
        Err(e) => e.kind() == io::ErrorKind::NotFound,
    };
    if !regular_or_new {
        return std::fs::write(path, text).map_err(|e| named(path, e));
    }
    let mut tmp = path.as_os_str().to_os_string();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text).map_err(|e| named(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| named(path, e))
}

/// `e` with `path` in front of its message, keeping its kind.
fn named(path: &Path, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pretty_with_a_trailing_newline_and_no_temporary_left() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("stats.json");
        write_json(&path, &serde_json::json!({"a": 1, "b": [true]})).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "{\n  \"a\": 1,\n  \"b\": [\n    true\n  ]\n}\n");
        write_json(&path, &2).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "2\n");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_symlink_is_written_through_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("target.json");
        std::fs::write(&target, "").unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        write_json(&link, &3).unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "3\n");
    }

    #[test]
    fn errors_name_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing/stats.json");
        let err = write_json(&path, &1).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
        assert!(err.to_string().contains("missing/stats.json"), "{err}");
        let bad = std::collections::HashMap::from([((1, 2), 3)]);
        let err = write_json(&dir.path().join("bad.json"), &bad).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidData);
        assert!(err.to_string().contains("bad.json"), "{err}");
    }
}
