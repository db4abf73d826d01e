//! Run directories (docs/design.md section 6): written under a temporary name beside the target and
//! renamed when complete, so a failed or killed run leaves no half-written outputs.
//!
//! Beside a target `<parent>/<name>` live, all hidden:
//! - `.<name>.lock`: the lock a run holds for its whole life (one run or resume per target);
//! - `.<name>.partial-PID`: the directory a run that cannot be resumed writes;
//! - `.<name>.partial`: the directory of a resumable (coupled) run, with its checkpoint;
//! - `.<name>.old-PID`: the run being replaced, moved aside for the instant between moving
//!   it out of the way and moving the new run in.
//!
//! A kill can leave any of these. Whoever next takes the target's lock finds them stale (their
//! process is gone) and either finishes what was interrupted or removes them, and says which
//! ([`Claim`]): a replacement cut short is completed (or the old run put back), stale partial
//! directories are removed. A finished run is never deleted before its replacement is in place.
//!
//! Every run directory holds [`MARKER`], which says it is peribridge's: `--force` replaces no
//! directory without it (or, for runs written before it existed, peribridge's `summary.json`).

pub mod dump;
pub mod plot;
pub mod report;
pub mod summary;

use std::fmt::Write as _;
use std::fs::File;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde_json::json;

use crate::error::InputError;

/// Options every run mode takes from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Run directory; default `runs/<scene>-<mode>`.
    pub out: Option<PathBuf>,
    /// Replace an existing run directory (and, for PD, accept a macro step above the stable limit).
    pub force: bool,
    /// Show a progress bar on the terminal.
    pub progress: bool,
    /// Stop once the run is set up, before its first step: every refusal of the run, LAMMPS's
    /// included, and none of its outputs (the run directory is removed). `peribridge check`.
    pub setup_only: bool,
}

/// The file in every run directory that says peribridge wrote it: its version, the mode, the
/// process, the scene file when known, and whether the run is complete.
pub const MARKER: &str = "peribridge-run.json";

/// `<parent>` (`.` for a bare name) and `<name>` of a target.
fn split(target: &Path) -> Result<(PathBuf, String)> {
    let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
    let name = target.file_name().with_context(|| format!("run directory {} has no name", target.display()))?;
    Ok((parent, name.to_string_lossy().into_owned()))
}

/// The partial directory of a resumable run: `<parent>/.<name>.partial`.
pub fn partial_dir(target: &Path) -> Result<PathBuf> {
    let (parent, name) = split(target)?;
    Ok(parent.join(format!(".{name}.partial")))
}

/// The lock file of a target: `<parent>/.<name>.lock`.
pub fn lock_path(target: &Path) -> Result<PathBuf> {
    let (parent, name) = split(target)?;
    Ok(parent.join(format!(".{name}.lock")))
}

/// Whether process `pid` is alive on this machine.
fn alive(pid: u32) -> bool {
    pid == std::process::id() || Path::new("/proc").join(pid.to_string()).exists()
}

/// Whether `path` is a symbolic link (which peribridge never makes beside a target).
fn is_link(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink())
}

/// Opens `options` at `path` without following a final symbolic link, and without waiting
/// (a FIFO there opens at once, to be refused as what it is).
pub fn open_nofollow(options: &mut std::fs::OpenOptions, path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK).open(path)
}

/// Creates the file `path` for writing, new: whatever is there is unlinked first (a symbolic or
/// hard link planted there loses its name, and what it points to is not written), and the file
/// is created exclusively.
fn create_file(path: &Path) -> std::io::Result<File> {
    if std::fs::symlink_metadata(path).is_ok_and(|m| !m.is_dir()) {
        std::fs::remove_file(path)?;
    }
    std::fs::OpenOptions::new().write(true).create_new(true).open(path)
}

/// Entries of a partial directory that peribridge did not write: a symbolic link, a hard link
/// to a file elsewhere, or anything but a regular file or directory. A resume appends to the
/// files there (LAMMPS's log, the user's dumps and averages), LAMMPS opening them itself, so
/// such an entry is refused before anything opens it.
fn foreign_entries(dir: &Path) -> Result<Vec<(PathBuf, &'static str)>> {
    use std::os::unix::fs::MetadataExt;
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let path = entry?.path();
        let m = std::fs::symlink_metadata(&path)?;
        let what = if m.file_type().is_symlink() {
            "a symbolic link"
        } else if m.is_dir() {
            found.extend(foreign_entries(&path)?);
            continue;
        } else if !m.is_file() {
            "not a regular file"
        } else if m.nlink() > 1 {
            "a hard link (its file has other names)"
        } else {
            continue;
        };
        found.push((path, what));
    }
    Ok(found)
}

/// Entries `<parent>/.<name>.<kind>-PID` whose process is no longer alive. A symbolic link,
/// anything but a directory, or a directory without peribridge's marker, with such a name is
/// not peribridge's: it is left alone, saying so.
fn stale(target: &Path, kind: &str) -> Result<Vec<(PathBuf, u32)>> {
    let (parent, name) = split(target)?;
    let prefix = format!(".{name}.{kind}-");
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir(&parent) else { return Ok(found) };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = file.strip_prefix(&prefix).and_then(|p| p.parse::<u32>().ok()) else { continue };
        if entry.file_type().is_ok_and(|t| t.is_symlink()) {
            note(format!("left {} alone: a symbolic link, which peribridge did not make", entry.path().display()));
        } else if !entry.file_type().is_ok_and(|t| t.is_dir()) || !is_peribridge_run(&entry.path()) {
            note(format!("left {} alone: not a directory of a peribridge run, which is all peribridge puts there", entry.path().display()));
        } else if !alive(pid) {
            found.push((entry.path(), pid));
        }
    }
    found.sort();
    Ok(found)
}

/// Reads `dir`'s marker, if it has one that parses.
fn marker(dir: &Path) -> Option<serde_json::Value> {
    small_json(&dir.join(MARKER)).filter(|v| v.get("peribridge").is_some())
}

/// A small JSON file (a marker) as a value, if it is a regular file that parses.
fn small_json(path: &Path) -> Option<serde_json::Value> {
    let bytes = crate::scene::read_regular(path, 16 << 20).ok()?;
    serde_json::from_slice(&bytes).ok()
}

/// Whether `dir` is recognisably a peribridge run: it has [`MARKER`], or (written before the
/// marker existed) a `summary.json` whose `versions.peribridge` says peribridge wrote it.
pub fn is_peribridge_run(dir: &Path) -> bool {
    marker(dir).is_some() || summary::signed(dir)
}

/// Whether the run in `dir` is complete: its marker says so and its `summary.json`, the last
/// file a run writes, is there and reads as a [`summary::Summary`] (a marker edited by hand
/// does not make a run). Only the rename into place is then left to do.
pub fn is_complete(dir: &Path) -> bool {
    marker(dir).is_some_and(|m| m["complete"] == true) && summary::Summary::read(dir).is_ok()
}

/// The scene file a run in `dir` was started from, if its marker recorded one.
pub fn scene_file(dir: &Path) -> Option<PathBuf> {
    marker(dir).and_then(|m| m["scene_file"].as_str().map(PathBuf::from))
}

/// Refuses a `target` that cannot become a run directory: anything that is not a directory,
/// an existing directory without `force`, and with `force` a directory peribridge did not
/// write. Nothing is changed.
pub fn check_target(target: &Path, force: bool) -> Result<()> {
    let refuse = |m: String| -> Result<()> { Err(InputError(m).into()) };
    match (std::fs::symlink_metadata(target), std::fs::metadata(target)) {
        (Err(_), _) => Ok(()),
        (Ok(_), Err(e)) => refuse(format!("--out {}: a link to nothing ({e}): choose another --out", target.display())),
        (Ok(_), Ok(m)) if !m.is_dir() => refuse(format!(
            "--out {}: exists and is not a directory: choose another --out (--force replaces run directories only)",
            target.display()
        )),
        _ if !force => {
            refuse(format!("run directory {} exists: choose another with --out, or pass --force to replace it", target.display()))
        }
        _ if !is_peribridge_run(target) => refuse(format!(
            "--force: {} is not a peribridge run directory (it has no {MARKER}, nor a summary.json peribridge wrote), so it is left alone: remove it yourself, or choose another --out",
            target.display()
        )),
        _ => Ok(()),
    }
}

/// An exclusive lock on a target, held for a run's life (`flock` on `.<name>.lock`): a second
/// run or resume of the same target is refused at once, naming the first's process. The lock
/// file is removed when released; the lock itself ends with the process, however it ends.
pub struct RunLock {
    path: PathBuf,
    file: Option<File>,
    /// Directories created for the lock file, removed again if still empty.
    created: Vec<PathBuf>,
}

impl RunLock {
    pub fn acquire(target: &Path) -> Result<Self> {
        use std::io::{Read, Seek, Write};
        use std::os::unix::fs::MetadataExt;
        let path = lock_path(target)?;
        let (parent, _) = split(target)?;
        let mut created = Vec::new();
        let mut p = parent.as_path();
        while !p.as_os_str().is_empty() && !p.exists() {
            created.push(p.to_path_buf());
            p = p.parent().unwrap_or(Path::new(""));
        }
        std::fs::create_dir_all(&parent).with_context(|| format!("creating {}", parent.display()))?;
        let mut lock = RunLock { path: path.clone(), file: None, created };
        // A link, a FIFO, a directory or a hard link to a file elsewhere, planted where the lock
        // belongs: the lock would follow it or write its pid into it.
        let planted = |lock: &mut RunLock, what: &str| -> anyhow::Error {
            lock.created.clear();
            InputError(format!(
                "{}: {what} where the lock file of {} belongs, which peribridge did not make and does not follow or write: remove it",
                path.display(),
                target.display()
            ))
            .into()
        };
        if std::fs::symlink_metadata(&path).is_ok_and(|m| !m.is_file() && !m.file_type().is_symlink()) {
            return Err(planted(&mut lock, "not a regular file (a directory, a FIFO, a socket)"));
        }
        loop {
            let mut file = match open_nofollow(std::fs::OpenOptions::new().read(true).write(true).create(true).truncate(false), &path) {
                Err(e) if e.raw_os_error() == Some(libc::ELOOP) => return Err(planted(&mut lock, "a symbolic link")),
                opened => opened.with_context(|| format!("opening the lock file {}", path.display()))?,
            };
            let meta = file.metadata().with_context(|| format!("reading the lock file {}", path.display()))?;
            if !meta.is_file() {
                return Err(planted(&mut lock, "not a regular file"));
            }
            if meta.nlink() > 1 {
                return Err(planted(&mut lock, "a hard link (its file has other names)"));
            }
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let mut text = String::new();
                    let _ = file.read_to_string(&mut text);
                    let holder = match text.trim().parse::<u32>() {
                        Ok(pid) => format!("peribridge process {pid}"),
                        Err(_) => "another peribridge process".to_string(),
                    };
                    // Not ours: the holder removes the file.
                    lock.created.clear();
                    return Err(InputError(format!(
                        "{} is in use by {holder} (lock {}): wait for it to end, or choose another --out",
                        target.display(),
                        path.display()
                    ))
                    .into());
                }
                Err(std::fs::TryLockError::Error(e)) => {
                    return Err(e).with_context(|| format!("locking {}", path.display()));
                }
            }
            // The holder before us may have removed the file between our open and our lock: the
            // lock must be on the file the path names now.
            let same = std::fs::symlink_metadata(&path)
                .ok()
                .zip(file.metadata().ok())
                .is_some_and(|(a, b)| a.ino() == b.ino() && a.dev() == b.dev());
            if !same {
                continue;
            }
            file.set_len(0)?;
            file.rewind()?;
            write!(file, "{}", std::process::id())?;
            lock.file = Some(file);
            return Ok(lock);
        }
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        if self.file.is_some() {
            // Removed while still held, so that no one can lock the file being removed.
            let _ = std::fs::remove_file(&self.path);
            self.file = None;
        }
        for dir in &self.created {
            if std::fs::remove_dir(dir).is_err() {
                break;
            }
        }
    }
}

/// A target claimed for a run: checked ([`check_target`]), locked ([`RunLock`]), and what kills
/// left beside it dealt with. Take it before the expensive set-up, so that a second run of the
/// same target is refused at once; create the [`RunDir`] from it when the input is accepted.
pub struct Claim {
    target: PathBuf,
    force: bool,
    lock: RunLock,
}

impl Claim {
    pub fn new(target: &Path, force: bool) -> Result<Self> {
        // Read from the text: `Path::components` drops a trailing `.`.
        let text = target.to_string_lossy();
        if matches!(text.trim_end_matches('/').rsplit('/').next(), Some("." | "..") | None) || text.trim_end_matches('/').is_empty() {
            bail!(InputError(format!(
                "--out {}: name the run directory itself (not `.`, `..` or a path ending in them)",
                target.display()
            )));
        }
        // LAMMPS writes its log and dumps into the directory: refused now, not after set-up.
        lammps_file_arg(&partial_dir(target)?.join("log.lammps"))?;
        check_target(target, force)?;
        let lock = RunLock::acquire(target)?;
        recover(target)?;
        // A replacement cut short may have put a run back in place.
        check_target(target, force)?;
        // Whatever the mode: a run there would strand what waits (`run --force` discards it).
        let partial = partial_dir(target)?;
        match partial_state(&partial) {
            PartialState::Checkpoint if !force => bail!(InputError(format!(
                "an interrupted run is waiting in {}: continue it with `peribridge run --resume {}`, or pass --force to start over (a coupled run with --force discards the checkpoint)",
                partial.display(),
                target.display()
            ))),
            PartialState::Complete if !force => bail!(InputError(format!(
                "a finished run is waiting in {} (it was killed before it was put in place): `peribridge run --resume {}` puts it in place, or pass --force to start over",
                partial.display(),
                target.display()
            ))),
            _ => {}
        }
        Ok(Claim { target: target.to_path_buf(), force, lock })
    }

    pub fn target(&self) -> &Path {
        &self.target
    }
}

/// Says on stderr what was done to a target's leftovers.
fn note(message: String) {
    eprintln!("peribridge: {message}");
}

/// Under the target's lock: finishes or undoes a replacement a kill interrupted (returns the
/// directory it moved into place), and removes stale partial directories of runs that cannot
/// be resumed.
fn recover(target: &Path) -> Result<Option<PathBuf>> {
    let partial = partial_dir(target)?;
    if is_link(&partial) {
        bail!(InputError(format!(
            "{}: a symbolic link where the partial directory of {} belongs, which peribridge did not make and does not follow: remove it",
            partial.display(),
            target.display()
        )));
    }
    let mut moved = None;
    let (old, partials) = (stale(target, "old")?, stale(target, "partial")?);
    let exists = std::fs::symlink_metadata(target).is_ok();
    if !exists && !old.is_empty() {
        // Killed between moving the previous run aside and moving the new one in.
        let candidates = std::iter::once(partial).chain(partials.iter().map(|(p, _)| p.clone()));
        let new = candidates.into_iter().find(|p| is_complete(p));
        let (from, what) = match new {
            Some(p) => (p, "put the finished run that was replacing it in place"),
            None => (old[old.len() - 1].0.clone(), "put back the run it held before (its replacement was not complete)"),
        };
        std::fs::rename(&from, target).with_context(|| format!("renaming {} to {}", from.display(), target.display()))?;
        note(format!("{} was left empty by a replacement a kill interrupted: {what}, from {}", target.display(), from.display()));
        moved = Some(from);
    }
    let left = |entries: Vec<(PathBuf, u32)>| entries.into_iter().filter(|(d, _)| moved.as_ref() != Some(d)).collect::<Vec<_>>();
    for (dir, pid) in left(old) {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
        note(format!(
            "removed {}, the run {} held before process {pid} replaced it (killed before it removed it)",
            dir.display(),
            target.display()
        ));
    }
    for (dir, pid) in left(partials) {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
        note(format!("removed {}, the partial directory of process {pid}, which is no longer running", dir.display()));
    }
    Ok(moved)
}

/// What a resumable run's partial directory holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartialState {
    Missing,
    /// A finished run: only the rename into place is left.
    Complete,
    /// A checkpoint to resume from.
    Checkpoint,
    /// Neither: the run was killed before its first checkpoint.
    Nothing,
}

pub fn partial_state(partial: &Path) -> PartialState {
    if !partial.exists() {
        PartialState::Missing
    } else if is_complete(partial) {
        PartialState::Complete
    } else if partial.join("checkpoint.json").is_file() {
        PartialState::Checkpoint
    } else {
        PartialState::Nothing
    }
}

/// What [`RunDir::reopen`] found.
pub enum Reopened {
    /// A checkpointed run to continue.
    Resume(RunDir),
    /// The run had finished; it is now in place here.
    Finished(PathBuf),
}

/// A file path as one word of a LAMMPS command (`log`, `dump`): quoted if it holds blanks, and
/// refused if it holds what LAMMPS would read as something else — a line break or other
/// control character (the end of the command), `$` (a variable), `#` (a comment), `&` (a
/// continuation) or a quote — or, in its directory, `*` or `%`, which a dump's file name reads
/// as the step and the rank (the file's own name may use them).
pub fn lammps_file_arg(path: &Path) -> std::result::Result<String, InputError> {
    let s = path.display().to_string();
    let dir = path.parent().map_or(String::new(), |p| p.display().to_string());
    let refused =
        s.chars().find(|&c| c.is_control() || !c.is_ascii() || "$#&\"'".contains(c)).or_else(|| dir.chars().find(|&c| "*%".contains(c)));
    match refused {
        Some(c) => Err(InputError(format!(
            "--out: {s:?} holds {c:?}, which LAMMPS would not read as part of a file name (its log and dumps are written there; it rewrites non-ASCII characters, and reads * and % in a dump's path as the step and the rank): choose a run directory of ASCII characters without control characters, $, #, &, quotes, * or %"
        ))),
        None if s.chars().any(char::is_whitespace) => Ok(format!("\"{s}\"")),
        None => Ok(s),
    }
}

/// The header of a 1-D profile CSV: reference position and displacement (Å, "_A" for Ångström).
pub const PROFILE_HEADER: [&str; 2] = ["x_A", "u_A"];

/// A run directory being written.
pub struct RunDir {
    tmp: PathBuf,
    target: PathBuf,
    force: bool,
    done: bool,
    /// Keep the partial directory if the run ends without `finish` (it holds a checkpoint).
    keep: bool,
    marker: serde_json::Value,
    /// Held until the directory is in place (or abandoned).
    _lock: RunLock,
}

impl RunDir {
    /// Starts the claimed target of a run that cannot be resumed (`mode` names it in the
    /// marker), in `.<name>.partial-PID`.
    pub fn create(claim: Claim, mode: &str) -> Result<Self> {
        let (parent, name) = split(&claim.target)?;
        let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if std::fs::symlink_metadata(&tmp).is_ok() {
            std::fs::remove_dir_all(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
        }
        std::fs::create_dir(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        Self::start(claim, tmp, mode)
    }

    /// Starts a run that can be checkpointed: its partial directory has a fixed name, so that
    /// `peribridge run --resume` finds it after a kill. One that holds a checkpoint or a
    /// finished run ([`Claim::new`] refused it without `force`), or neither (killed before its
    /// first checkpoint) is removed, saying so for the latter.
    pub fn create_resumable(claim: Claim, scene_file: Option<&Path>) -> Result<Self> {
        let tmp = partial_dir(&claim.target)?;
        let state = partial_state(&tmp);
        match state {
            PartialState::Missing => {}
            _ => {
                std::fs::remove_dir_all(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
                if state == PartialState::Nothing {
                    note(format!("removed {}: a run killed before its first checkpoint left it, with nothing to resume", tmp.display()));
                }
            }
        }
        std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut dir = Self::start(claim, tmp, "coupled")?;
        if let Some(path) = scene_file {
            dir.marker["scene_file"] = json!(path.display().to_string());
            dir.write_marker()?;
        }
        Ok(dir)
    }

    fn start(claim: Claim, tmp: PathBuf, mode: &str) -> Result<Self> {
        let marker = json!({ "peribridge": env!("CARGO_PKG_VERSION"), "mode": mode, "pid": std::process::id(), "complete": false });
        let dir = RunDir { tmp, target: claim.target, force: claim.force, done: false, keep: false, marker, _lock: claim.lock };
        dir.write_marker()?;
        Ok(dir)
    }

    fn write_marker(&self) -> Result<()> {
        crate::files::write_atomic(&self.tmp.join(MARKER), &(serde_json::to_string_pretty(&self.marker)? + "\n"))
    }

    /// Reopens the partial directory of an interrupted run of `target` under its lock: a
    /// checkpoint to resume, or a finished run, which is put in place. Anything else is refused
    /// with what to do.
    pub fn reopen(target: &Path) -> Result<Reopened> {
        let partial = partial_dir(target)?;
        let lock = RunLock::acquire(target)?;
        if recover(target)?.is_some_and(|from| from == partial) {
            return Ok(Reopened::Finished(target.to_path_buf()));
        }
        let exists = std::fs::symlink_metadata(target).is_ok();
        if partial.is_dir() {
            if let Some((path, what)) = foreign_entries(&partial)?.into_iter().next() {
                return Err(InputError(format!(
                    "{} is {what}, which peribridge does not make: the resume would write through it; remove it, then resume",
                    path.display()
                ))
                .into());
            }
        }
        match partial_state(&partial) {
            PartialState::Missing if exists => Err(InputError(format!(
                "no interrupted run to resume: {} does not exist, and {} is {}",
                partial.display(),
                target.display(),
                if is_peribridge_run(target) { "a finished run" } else { "not a peribridge run" }
            ))
            .into()),
            PartialState::Missing => {
                Err(InputError(format!("no interrupted run to resume: neither {} nor {} exists", partial.display(), target.display()))
                    .into())
            }
            PartialState::Nothing => {
                let scene = scene_file(&partial).map_or("SCENE".to_string(), |p| p.display().to_string());
                Err(InputError(format!(
                    "nothing to resume: {} holds no checkpoint (the run was killed before its first one; `output.checkpoint_interval` sets how often a run takes one, and SIGINT/SIGTERM take one too): start over with `peribridge run {scene} --out {} --force`, which removes it",
                    partial.display(),
                    target.display()
                ))
                .into())
            }
            state => {
                let marker = marker(&partial).unwrap_or_else(|| json!({ "peribridge": env!("CARGO_PKG_VERSION") }));
                let dir = RunDir { tmp: partial, target: target.to_path_buf(), force: true, done: false, keep: true, marker, _lock: lock };
                if state == PartialState::Complete {
                    // Killed after the run was complete, before it was in place.
                    remove_if_present(&dir.path("checkpoint.json"))?;
                    let dir = dir.finish()?;
                    note(format!("the run had finished before it was killed: put in place in {}", dir.display()));
                    return Ok(Reopened::Finished(dir));
                }
                Ok(Reopened::Resume(dir))
            }
        }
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
        self.write_text(name, &s)
    }

    /// Writes `field_*.csv`: reference coordinates and displacements of coarse points (Å).
    pub fn write_field<'a>(&self, name: &str, dim: usize, points: impl Iterator<Item = (&'a [f64; 3], &'a [f64; 3])>) -> Result<()> {
        let header: &[&str] = if dim == 2 { &["X_A", "Y_A", "ux_A", "uy_A"] } else { &["X_A", "Y_A", "Z_A", "ux_A", "uy_A", "uz_A"] };
        self.write_csv(name, header, points.map(|(x, u)| x[..dim].iter().chain(&u[..dim]).copied().collect()))
    }

    /// Writes `name`; a symbolic link there (planted in a kept partial directory) is refused.
    pub fn write_text(&self, name: &str, text: &str) -> Result<()> {
        use std::io::Write;
        create_file(&self.path(name)).and_then(|mut f| f.write_all(text.as_bytes())).with_context(|| format!("writing {name}"))
    }

    pub fn write_json(&self, name: &str, value: &impl serde::Serialize) -> Result<()> {
        self.write_text(name, &(serde_json::to_string_pretty(value)? + "\n"))
    }

    /// Marks the run complete: from here on a kill leaves a finished run, which the next
    /// `run --resume` (or, for the other modes, the next run of the target during a
    /// replacement) puts in place.
    pub fn mark_complete(&mut self) -> Result<()> {
        if self.marker["complete"] != true {
            self.marker["complete"] = json!(true);
            self.write_marker()?;
        }
        Ok(())
    }

    /// Puts the finished directory in place and returns the target. A run it replaces is
    /// moved aside first (`.<name>.old-PID`) and removed only once the new one is in place.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.mark_complete()?;
        let target = self.target.clone();
        if std::fs::symlink_metadata(&target).is_ok() {
            if !self.force || !is_peribridge_run(&target) {
                self.keep = true;
                bail!(
                    "{} appeared while the run was going, and is not replaced: the finished run is kept in {}",
                    target.display(),
                    self.tmp.display()
                );
            }
            let (parent, name) = split(&target)?;
            let old = parent.join(format!(".{name}.old-{}", std::process::id()));
            std::fs::rename(&target, &old).with_context(|| format!("moving {} aside to {}", target.display(), old.display()))?;
            if let Err(e) = std::fs::rename(&self.tmp, &target) {
                let _ = std::fs::rename(&old, &target);
                self.keep = true;
                return Err(e).with_context(|| format!("renaming {} to {}", self.tmp.display(), target.display()));
            }
            self.done = true;
            if let Err(e) = std::fs::remove_dir_all(&old) {
                eprintln!("warning: could not remove {}, the run {} replaced: {e}", old.display(), target.display());
            }
        } else {
            std::fs::rename(&self.tmp, &target).with_context(|| format!("renaming {} to {}", self.tmp.display(), target.display()))?;
            self.done = true;
        }
        Ok(target)
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if !self.done && !self.keep {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// Removes `path` if it is there.
pub fn remove_if_present(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e).with_context(|| format!("removing {}", path.display())),
        _ => Ok(()),
    }
}

/// Reads a CSV written by [`RunDir::write_csv`]: its header and rows.
/// Every row must have the header's number of finite numbers: a file cut short or edited is an
/// [`InputError`] naming it and the line.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let bad = |what: String| -> anyhow::Error { InputError(format!("{}: {what}", path.display())).into() };
    let bytes = crate::scene::read_regular(path, 1 << 30).map_err(|e| bad(format!("cannot be read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|_| bad("is not UTF-8 text".into()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().ok_or_else(|| bad("is empty".into()))?.split(',').map(str::to_string).collect();
    let rows = lines
        .enumerate()
        .filter(|(_, l)| !l.is_empty())
        .map(|(k, l)| {
            let row: Vec<f64> = l
                .split(',')
                .map(|c| c.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
                .collect::<Option<_>>()
                .ok_or_else(|| bad(format!("line {}: not {} finite numbers: {l:?}", k + 2, header.len())))?;
            if row.len() != header.len() {
                return Err(bad(format!("line {}: {} numbers where the header has {}", k + 2, row.len(), header.len())));
            }
            Ok(row)
        })
        .collect::<Result<_>>()?;
    Ok((header, rows))
}
