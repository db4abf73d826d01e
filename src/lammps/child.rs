//! Validation of a LAMMPS input in a child `lmp` process.
//!
//! A LAMMPS built without exceptions (Debian's 2021 `liblammps`) calls `exit()` on an error, so
//! an in-process error would end peribridge without a message. Running the same set-up commands
//! with `run 0` in a child first turns such an error into LAMMPS's own message.

use std::path::Path;
use std::process::Command;

use super::{LammpsError, Result};

/// Runs `script` in the `lmp` executable and returns LAMMPS's `ERROR` line if it fails.
pub fn validate_in_child(lmp: &Path, script: &str) -> Result<()> {
    // A new directory of an unguessable name: a fixed one in /tmp could be a planted link.
    let tmp = tempfile::Builder::new()
        .prefix("peribridge-validate-")
        .tempdir()
        .map_err(|e| LammpsError::Child { message: format!("temporary dir: {e}") })?;
    let dir = tmp.path();
    let input = dir.join("in.validate");
    std::fs::write(&input, script).map_err(|e| LammpsError::Child { message: format!("write {}: {e}", input.display()) })?;
    let out = Command::new(lmp).args(["-log", "none", "-nocite", "-echo", "none", "-in"]).arg(&input).current_dir(dir).output();
    drop(tmp);
    let out = out.map_err(|e| LammpsError::Child { message: format!("cannot run {}: {e}", lmp.display()) })?;
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    match text.lines().find(|l| l.trim_start().starts_with("ERROR")) {
        Some(line) => Err(LammpsError::Child { message: line.trim().to_string() }),
        None if !out.status.success() => Err(LammpsError::Child { message: format!("lmp exited with {}", out.status) }),
        None => Ok(()),
    }
}
