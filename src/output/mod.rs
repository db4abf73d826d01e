//! Run directories (DESIGN.md section 6): written under a temporary name beside the target and
//! renamed when complete, so a failed or killed run leaves no half-written outputs.

pub mod plot;
pub mod report;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// Options every run mode takes from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Run directory; default `runs/<scene>-<mode>`.
    pub out: Option<PathBuf>,
    /// Replace an existing run directory (and, for PD, accept a macro step above the stable limit).
    pub force: bool,
    /// Show a progress bar on the terminal.
    pub progress: bool,
}

/// A run directory being written.
pub struct RunDir {
    tmp: PathBuf,
    target: PathBuf,
    force: bool,
    done: bool,
    /// Keep the partial directory if the run ends without `finish` (it holds a checkpoint).
    keep: bool,
}

/// The partial directory of a resumable run: `<parent>/.<name>.partial`.
pub fn partial_dir(target: &Path) -> Result<PathBuf> {
    let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = target.file_name().context("run directory has no name")?.to_string_lossy();
    Ok(parent.join(format!(".{name}.partial")))
}

impl RunDir {
    /// Starts `target`; refuses an existing one unless `force`.
    pub fn create(target: &Path, force: bool) -> Result<Self> {
        if target.exists() && !force {
            bail!("run directory {} exists: choose another with --out, or pass --force to replace it", target.display());
        }
        let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
        let name = target.file_name().context("run directory has no name")?.to_string_lossy();
        let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        Ok(RunDir { tmp, target: target.to_path_buf(), force, done: false, keep: false })
    }

    /// Starts a run that can be checkpointed: its partial directory has a fixed name, so that
    /// `peribridge run --resume` finds it after a kill. An existing one is refused unless `force`.
    pub fn create_resumable(target: &Path, force: bool) -> Result<Self> {
        if target.exists() && !force {
            bail!("run directory {} exists: choose another with --out, or pass --force to replace it", target.display());
        }
        let tmp = partial_dir(target)?;
        if tmp.exists() {
            if !force {
                bail!(
                    "an interrupted run is waiting in {}: continue it with `peribridge run --resume {}`, or pass --force to start over",
                    tmp.display(),
                    target.display()
                );
            }
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        Ok(RunDir { tmp, target: target.to_path_buf(), force, done: false, keep: false })
    }

    /// Reopens the partial directory of an interrupted run of `target`.
    pub fn reopen(target: &Path) -> Result<Self> {
        let tmp = partial_dir(target)?;
        if !tmp.join("checkpoint.json").is_file() {
            bail!("no interrupted run to resume: {} has no checkpoint.json", tmp.display());
        }
        Ok(RunDir { tmp, target: target.to_path_buf(), force: true, done: false, keep: true })
    }

    /// From now on a failed or killed run leaves its partial directory (and checkpoint).
    pub fn keep_on_failure(&mut self) {
        self.keep = true;
    }

    /// Path of a file inside the (temporary) directory.
    pub fn path(&self, name: &str) -> PathBuf {
        self.tmp.join(name)
    }

    /// Writes a CSV file with a header line and rows of numbers.
    pub fn write_csv(&self, name: &str, header: &[&str], rows: impl IntoIterator<Item = Vec<f64>>) -> Result<()> {
        let mut s = header.join(",");
        s.push('\n');
        for row in rows {
            let cells: Vec<String> = row.iter().map(|v| format!("{v:.10e}")).collect();
            let _ = writeln!(s, "{}", cells.join(","));
        }
        std::fs::write(self.path(name), s).with_context(|| format!("writing {name}"))
    }

    /// Writes `field_*.csv`: reference coordinates and displacements of coarse points.
    pub fn write_field<'a>(&self, name: &str, dim: usize, points: impl Iterator<Item = (&'a [f64; 3], &'a [f64; 3])>) -> Result<()> {
        let header: &[&str] = if dim == 2 { &["X", "Y", "ux", "uy"] } else { &["X", "Y", "Z", "ux", "uy", "uz"] };
        self.write_csv(name, header, points.map(|(x, u)| x[..dim].iter().chain(&u[..dim]).copied().collect()))
    }

    pub fn write_json(&self, name: &str, value: &impl serde::Serialize) -> Result<()> {
        let text = serde_json::to_string_pretty(value)?;
        std::fs::write(self.path(name), text + "\n").with_context(|| format!("writing {name}"))
    }

    /// Renames the finished directory to its target and returns the target.
    pub fn finish(mut self) -> Result<PathBuf> {
        if self.target.exists() && self.force {
            std::fs::remove_dir_all(&self.target).with_context(|| format!("replacing {}", self.target.display()))?;
        }
        std::fs::rename(&self.tmp, &self.target).with_context(|| format!("renaming to {}", self.target.display()))?;
        self.done = true;
        Ok(self.target.clone())
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if !self.done && !self.keep {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// Replaces `path` by `text` through a temporary file and a rename, so a reader never sees a
/// torn file.
pub fn write_atomic(path: &Path, text: &str) -> Result<()> {
    // Unique per process and call: threads of one process may write the same file.
    static COUNT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = path.with_extension(format!("tmp-{}-{n}", std::process::id()));
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))
}

/// Reads a CSV written by [`RunDir::write_csv`]: its header and rows.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().context("empty CSV")?.split(',').map(str::to_string).collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(|c| c.trim().parse::<f64>().with_context(|| format!("{}: bad number {c:?}", path.display()))).collect())
        .collect::<Result<_>>()?;
    Ok((header, rows))
}
