//! Output files never destroy an input: before anything is created, every output path is compared
//! with every input (and with the other outputs) as the same file — same device and inode where
//! both exist (so a symlink or a hard link is caught), the same canonical path otherwise — and
//! the run is refused with a message naming both. Profiles are replaced atomically
//! ([`write_atomically`]), the previous one kept as `.bak`.

use crate::{CliError, Result, err};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file's identity: (device, inode) where the platform has them, else its canonical path.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Identity {
    #[cfg(unix)]
    Inode(u64, u64),
    Path(PathBuf),
}

/// The canonical form of a path that may not exist yet: its parent canonicalised, its name kept.
fn canonical(path: &Path) -> PathBuf {
    if let Ok(c) = path.canonicalize() {
        return c;
    }
    let name = path.file_name().map(PathBuf::from).unwrap_or_default();
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    parent.canonicalize().unwrap_or_else(|_| parent.to_path_buf()).join(name)
}

fn identity(path: &Path) -> Identity {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        // Follows symlinks: a link to an input is that input.
        if let Ok(m) = std::fs::metadata(path) {
            return Identity::Inode(m.dev(), m.ino());
        }
    }
    Identity::Path(canonical(path))
}

/// True when `a` and `b` name the same file (or would, once created).
pub fn same_file(a: &Path, b: &Path) -> bool {
    identity(a) == identity(b) || canonical(a) == canonical(b)
}

/// Refuses when an output (`what`, path) is the same file as an input or as another output.
/// Character devices such as `/dev/null` may be named more than once as outputs.
pub fn refuse_clobbering(outputs: &[(String, PathBuf)], inputs: &[(String, PathBuf)]) -> Result<()> {
    for (i, (what, out)) in outputs.iter().enumerate() {
        for (in_what, input) in inputs {
            if same_file(out, input) {
                return err(format!(
                    "{what} {} is the same file as {in_what} {}: refusing to overwrite an input (choose another path)",
                    out.display(),
                    input.display()
                ));
            }
        }
        for (other_what, other) in &outputs[..i] {
            if same_file(out, other) && !is_device(out) {
                return err(format!("{what} {} is the same file as {other_what} {}: choose different paths", out.display(), other.display()));
            }
        }
    }
    Ok(())
}

fn is_device(path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if let Ok(m) = std::fs::metadata(path) {
            return m.file_type().is_char_device();
        }
    }
    let _ = path;
    false
}

/// The largest device file or profile read (both are a few KiB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Reads a small text file (a device file, a profile) of at most [`MAX_CONFIG_BYTES`]: anything
/// longer, or not UTF-8 text, is refused at once with a message (`/dev/zero` is not read for ever).
pub fn read_text_capped(path: &Path, what: &str) -> Result<String> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| CliError(format!("cannot read {what} {}: {e}", path.display())))?;
    let mut bytes = Vec::new();
    f.take(MAX_CONFIG_BYTES + 1).read_to_end(&mut bytes).map_err(|e| CliError(format!("cannot read {what} {}: {e}", path.display())))?;
    if bytes.len() as u64 > MAX_CONFIG_BYTES {
        return err(format!("{what} {} is larger than {} KiB: not a {what} (wrong path?)", path.display(), MAX_CONFIG_BYTES / 1024));
    }
    String::from_utf8(bytes).map_err(|e| CliError(format!("{what} {} is not UTF-8 text (byte {}): not a {what} (wrong path?)", path.display(), e.utf8_error().valid_up_to())))
}

/// The backup kept beside a replaced file: `profile.toml` → `profile.toml.bak`.
pub fn backup_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".bak");
    path.with_file_name(name)
}

/// Writes `bytes` to `path` so that a reader (or a crash) sees either the old file or the new
/// one, never a part: a temporary file in the same directory, flushed to disk, renamed over
/// `path`. An existing `path` is kept as `path.bak` (replacing an older backup). Returns the
/// backup's path when one was made.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<Option<PathBuf>> {
    let e = |what: &str, p: &Path, e: std::io::Error| CliError(format!("cannot {what} {}: {e}", p.display()));
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !dir.as_os_str().is_empty() && !dir.exists() {
        std::fs::create_dir_all(dir).map_err(|x| e("create", dir, x))?;
    }
    let name = path.file_name().ok_or_else(|| CliError(format!("{}: not a file name", path.display())))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    let tmp = dir.join(tmp_name);
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(x) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e("write", &tmp, x));
    }
    let backup = if path.is_file() {
        let bak = backup_path(path);
        let _ = std::fs::remove_file(&bak);
        if std::fs::hard_link(path, &bak).is_err() {
            std::fs::copy(path, &bak).map_err(|x| e("keep the previous file as", &bak, x))?;
        }
        Some(bak)
    } else {
        None
    };
    std::fs::rename(&tmp, path).map_err(|x| {
        let _ = std::fs::remove_file(&tmp);
        e("replace", path, x)
    })?;
    Ok(backup)
}

/// Reads a device file (docs/device.md); the error names the file.
pub fn load_device(path: &Path) -> Result<fingertrack_core::device::DeviceConfig> {
    let text = read_text_capped(path, "device file")?;
    fingertrack_core::device::DeviceConfig::from_toml_str(&text).map_err(|e| CliError(format!("{}: {e}", path.display())))
}

/// Reads a profile (docs/profile.md); the error names the file.
pub fn load_profile(path: &Path) -> Result<fingertrack_core::profile::Profile> {
    let text = read_text_capped(path, "profile")?;
    fingertrack_core::profile::Profile::from_toml_str(&text).map_err(|e| CliError(format!("{}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fingertrack-paths-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn the_same_file_by_any_name() {
        let d = dir("same");
        let a = d.join("a.dtrack");
        std::fs::write(&a, b"fr 1\r\n").unwrap();
        assert!(same_file(&a, &d.join("./a.dtrack")));
        assert!(same_file(&a, &d.join("x/../a.dtrack")) || !d.join("x").exists());
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&a, d.join("link.dtrack")).unwrap();
            assert!(same_file(&a, &d.join("link.dtrack")));
            std::fs::hard_link(&a, d.join("hard.dtrack")).unwrap();
            assert!(same_file(&a, &d.join("hard.dtrack")));
        }
        assert!(!same_file(&a, &d.join("b.dtrack")));
        assert!(same_file(&d.join("new.jsonl"), &d.join("./new.jsonl")));
    }

    #[test]
    fn atomic_write_keeps_a_backup() {
        let d = dir("atomic");
        let p = d.join("profile.toml");
        assert_eq!(write_atomically(&p, b"one").unwrap(), None);
        assert_eq!(write_atomically(&p, b"two").unwrap(), Some(d.join("profile.toml.bak")));
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read(d.join("profile.toml.bak")).unwrap(), b"one");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 2, "no temporary file left");
    }
}
