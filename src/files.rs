//! Files replaced whole: written under a name of their own beside their path and renamed into
//! place, so that a reader never sees half a file and a link at the path is replaced, never
//! written through. The run directories (`output`) and the material table's cache use them.

use std::path::Path;

use anyhow::{Context, Result};

/// Replaces `path` by `text` through a temporary file and a rename, so a reader never sees a
/// torn file. On failure (a full disk) the temporary file is removed again.
pub fn write_atomic(path: &Path, text: &str) -> Result<()> {
    written_into_place(path, |tmp| {
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(tmp)
            .and_then(|mut f| std::io::Write::write_all(&mut f, text.as_bytes()))
            .with_context(|| format!("writing {}", tmp.display()))
    })
}

/// `path` written by `write` under a name of its own beside it, then renamed into place: a
/// link at `path` is replaced, never written through, and a reader never sees half a file.
pub fn written_into_place(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    // Unique per process and call: threads of one process may write the same file.
    static COUNT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path.file_name().map_or("file".into(), |n| n.to_string_lossy().into_owned());
    // Ending in the name, so that its extension says the format (a PNG encoder reads it).
    let tmp = path.with_file_name(format!(".tmp-{}-{n}-{name}", std::process::id()));
    if std::fs::symlink_metadata(&tmp).is_ok() {
        std::fs::remove_file(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    }
    let written = write(&tmp).and_then(|()| std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display())));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
