//! Checkpoints of a coupled run: the whole state at a step boundary — LAMMPS's atoms, every
//! supercell with its rates and the accelerations it will reuse, the PD body with its last
//! forces, the r-RESPA phase, the step counter and the diagnostics so far — so that a killed run
//! continues bit for bit (`peribridge run --resume`). JSON with round-trip floats; written to a
//! temporary file and renamed, so a kill never leaves a torn checkpoint.
//!
//! A checkpoint is input like a scene file, and is checked as strictly: its version, the scene
//! it holds (validated as a scene file is), and then against itself and against the run the
//! scene builds ([`Checkpoint::check`]): the step within the run and on one of its stops, the
//! diagnostics one per stop passed, every array of the atoms, the zone and the PD body of the
//! length the scene gives. A mismatch is refused (exit 2) naming the file and what is wrong.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::coupling::handles::CellId;
use crate::coupling::macro_side::MacroState;
use crate::coupling::zone::ZoneState;
use crate::error::InputError;
use crate::output::report::EnergySample;
use crate::scene::Scene;

/// The checkpoint format this build reads. 3: the scene file's path and hash (`source`).
pub const CHECKPOINT_VERSION: u32 = 3;
pub const FILE: &str = "checkpoint.json";

/// A 1-D profile: macro step, atoms (x, u), macro points (x, u).
pub type Profile = (u64, Vec<(f64, f64)>, Vec<(f64, f64)>);

/// The scene file a run was started from: its absolute path and a hash of its text, so that a
/// resume notices the file edited since.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneSource {
    pub path: PathBuf,
    /// FNV-1a (64 bit) of the file's bytes, in hex: a change detector, not a signature.
    pub fnv1a64: String,
}

impl SceneSource {
    /// The source of the scene file at `path`, if it can be read.
    pub fn of_file(path: &Path) -> Option<Self> {
        let path = std::fs::canonicalize(path).ok()?;
        let text = read_capped(&path)?;
        Some(SceneSource { fnv1a64: fnv1a64(&text), path })
    }

    /// Whether the file is still there, and if so whether its text is still the one hashed.
    pub fn changed(&self) -> Option<bool> {
        let text = read_capped(&self.path)?;
        Some(fnv1a64(&text) != self.fnv1a64)
    }
}

/// The largest checkpoint read (bytes): wave2d's whole state is ~100 MB of JSON.
const MAX_BYTES: u64 = 1 << 30;

/// A scene file's bytes, if it is a regular file of at most 64 MiB.
fn read_capped(path: &Path) -> Option<Vec<u8>> {
    crate::scene::read_regular(path, 64 << 20).ok()
}

/// The way forward from a checkpoint that cannot be resumed.
fn start_over(scene_file: Option<&Path>, target: &Path) -> String {
    let scene = scene_file.map_or("SCENE".to_string(), |p| p.display().to_string());
    format!("start over with `peribridge run {scene} --out {} --force`", target.display())
}

/// FNV-1a, 64 bit, in hex.
pub fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    pub version: u32,
    pub scene: Scene,
    /// The scene file the run was started from, when it was started from one.
    pub source: Option<SceneSource>,
    /// `--force` of the original run (a macro step above the stable limit stays accepted).
    pub force: bool,
    pub step: u64,
    /// LAMMPS's x and v of A ∪ T by id (T's entries are replaced by the zone's x^n, v^n).
    pub atom_x: Vec<f64>,
    pub atom_v: Vec<f64>,
    pub zone: ZoneState,
    pub side: MacroState,
    pub samples: Vec<EnergySample>,
    pub removed: Vec<f64>,
    /// The load's work at each sample (eV; empty without a `[load]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub work: Vec<f64>,
    pub profiles: Vec<Profile>,
    pub loop_seconds: f64,
    /// FNV-1a of the checkpoint's own text with this field [`UNSEALED`]: an edit or a
    /// corruption that leaves the checkpoint consistent with itself (another `duration`, a
    /// `name`) is noticed. A check against accidents, not a signature. Set by [`write`](Self::write).
    pub digest: String,
}

/// The digest's value while the digest is computed.
pub const UNSEALED: &str = "0000000000000000";

/// What the run the checkpoint's scene builds has, before the checkpoint is put back: its
/// fresh zone and macro side, and its sizes.
pub struct Expected<'a> {
    pub zone: &'a ZoneState,
    pub side: &'a MacroState,
    /// Atoms in LAMMPS.
    pub atoms: usize,
    /// Entries of a profile: atoms of A and T, and free PD points.
    pub profile_atoms: usize,
    pub profile_points: usize,
}

/// `name` of `len` entries where `want` are expected.
fn length(name: &str, len: usize, want: usize) -> Result<(), String> {
    if len == want {
        Ok(())
    } else {
        Err(format!("`{name}` has {len} entries where the scene's run has {want}"))
    }
}

impl Checkpoint {
    /// The text of the checkpoint with `digest` its own.
    fn sealed(&self) -> anyhow::Result<(String, String)> {
        let mut c = self.clone();
        c.digest = UNSEALED.into();
        let text = serde_json::to_string(&c)?;
        let tail = format!("\"digest\":\"{UNSEALED}\"}}");
        anyhow::ensure!(text.ends_with(&tail), "checkpoint: the digest is not the last field");
        let digest = fnv1a64(text.as_bytes());
        let sealed = format!("{}\"digest\":\"{digest}\"}}", &text[..text.len() - tail.len()]);
        Ok((sealed, digest))
    }

    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        crate::files::write_atomic(&dir.join(FILE), &self.sealed()?.0)
    }

    /// Reads the checkpoint in `dir` (the partial directory of `target`), with its scene
    /// validated. Every failure is an [`InputError`] naming the file.
    pub fn read(dir: &Path, target: &Path) -> anyhow::Result<Self> {
        let path = dir.join(FILE);
        let cannot = |e: std::io::Error| InputError(format!("{}: cannot be read: {e}", path.display()));
        let text = String::from_utf8(crate::scene::read_regular(&path, MAX_BYTES).map_err(cannot)?)
            .map_err(|e| InputError(format!("{}: cannot be read: not UTF-8 ({e})", path.display())))?;
        let parsed = serde_json::from_str::<serde_json::Value>(&text);
        let scene_file = parsed.as_ref().ok().and_then(|v| v["source"]["path"].as_str()).map(PathBuf::from);
        let again = start_over(scene_file.as_deref(), target);
        let refuse = |what: String| -> anyhow::Error { InputError(format!("{}: {what}; {again}", path.display())).into() };
        let value = parsed.map_err(|e| refuse(format!("is not a peribridge checkpoint (not JSON: {e})")))?;
        let version = value.get("version").and_then(serde_json::Value::as_u64);
        if version != Some(CHECKPOINT_VERSION as u64) {
            let found = version.map_or("no version".to_string(), |v| format!("checkpoint version {v}"));
            return Err(refuse(format!(
                "is {found}; this peribridge reads version {CHECKPOINT_VERSION} only (resume it with the peribridge that wrote it)"
            )));
        }
        // The scene inside is input like any scene file: validated as strictly, before any of it
        // reaches LAMMPS, so that an edited checkpoint cannot carry what a scene file may not.
        let scene = value.get("scene").cloned().ok_or_else(|| refuse("has no `scene`".into()))?;
        let scene = Scene::from_value(scene).map_err(|e| refuse(format!("the scene it holds: {e}")))?;
        let mut c: Checkpoint = serde_json::from_value(value.clone()).map_err(|e| refuse(Self::which_field(&value, e)))?;
        c.scene = scene;
        Ok(c)
    }

    /// The top-level field a deserialisation error `e` of `value` comes from, with the error.
    fn which_field(value: &serde_json::Value, e: serde_json::Error) -> String {
        use serde_json::from_value as from;
        let field = |k: &str| value.get(k).cloned().unwrap_or(serde_json::Value::Null);
        let bad = |k: &str| -> Option<String> {
            // Optional: `source` (a scene given inline), `work` (empty without a load).
            let optional = matches!(k, "source" | "work");
            if value.get(k).is_none() && !optional {
                return Some(format!("`{k}` is missing"));
            }
            value.get(k)?;
            let v = field(k);
            let err = match k {
                "source" => from::<Option<SceneSource>>(v).err(),
                "force" => from::<bool>(v).err(),
                "step" => from::<u64>(v).err(),
                "atom_x" | "atom_v" | "removed" | "work" => from::<Vec<f64>>(v).err(),
                "zone" => from::<ZoneState>(v).err(),
                "side" => from::<MacroState>(v).err(),
                "samples" => from::<Vec<EnergySample>>(v).err(),
                "profiles" => from::<Vec<Profile>>(v).err(),
                "loop_seconds" => from::<f64>(v).err(),
                "digest" => from::<String>(v).err(),
                _ => None,
            };
            err.map(|err| format!("`{k}`: {err}"))
        };
        let fields = [
            "source",
            "force",
            "step",
            "atom_x",
            "atom_v",
            "zone",
            "side",
            "samples",
            "removed",
            "work",
            "profiles",
            "loop_seconds",
            "digest",
        ];
        fields.iter().find_map(|k| bad(k)).unwrap_or_else(|| format!("is not a peribridge checkpoint: {e}"))
    }

    /// Checks the checkpoint against itself and against `expected`, the run its scene builds;
    /// `path` names it in the message.
    pub fn check(&self, path: &Path, target: &Path, expected: &Expected) -> anyhow::Result<()> {
        let again = start_over(self.source.as_ref().map(|s| s.path.as_path()), target);
        self.mismatch(expected, path.parent().unwrap_or(Path::new("."))).map_err(|what| {
            InputError(format!(
                "{}: {what}: the checkpoint does not belong to the run its scene builds, and cannot be resumed; {again}",
                path.display()
            ))
        })?;
        if self.sealed()?.1 != self.digest {
            return Err(InputError(format!(
                "{}: its `digest` does not match its content: it was edited or damaged after it was written, and cannot be resumed; {again}",
                path.display()
            ))
            .into());
        }
        Ok(())
    }

    /// What does not match; `dir` is the partial directory (2-D runs keep their fields there).
    fn mismatch(&self, e: &Expected, dir: &Path) -> Result<(), String> {
        let s = &self.scene;
        let (total, every, per_macro) = (s.md_steps(), s.energy_every(), s.md_steps_per_macro());
        let step = self.step;
        let stops = s.stops();
        if step >= total {
            return Err(format!("`step` {step} is not before the end of the run ({total} MD steps): a finished run takes no checkpoint"));
        }
        if !step.is_multiple_of(per_macro) || (step != 0 && !stops.contains(&step)) {
            return Err(format!(
                "`step` {step} is not one of the run's stops on a macro step (every {per_macro} MD steps), where checkpoints are taken"
            ));
        }
        // The stops passed, each with its samples and profiles taken.
        let passed: Vec<u64> = std::iter::once(0).chain(stops.iter().copied().filter(|&t| t > 0 && t <= step)).collect();
        let times: Vec<f64> = passed.iter().filter(|&&t| t % every == 0).map(|&t| t as f64 * s.time.md_step).collect();
        length("samples", self.samples.len(), times.len())?;
        if let Some(k) = (0..times.len()).find(|&k| self.samples[k].t != times[k]) {
            return Err(format!("`samples[{k}].t` is {} ps where the run samples at {} ps", self.samples[k].t, times[k]));
        }
        length("removed", self.removed.len(), times.len())?;
        length("work", self.work.len(), if s.load.is_some() { times.len() } else { 0 })?;
        let profiles: Vec<u64> = passed
            .iter()
            .filter(|&&t| t % per_macro == 0 && s.output.profiles.contains(&(t / per_macro)))
            .map(|&t| t / per_macro)
            .collect();
        let have: Vec<u64> = self.profiles.iter().map(|p| p.0).collect();
        if crate::lattice::Lattice::new(s.lattice.kind, 1.0).dim() == 1 {
            if have != profiles {
                return Err(format!("`profiles` are of macro steps {have:?} where the run has taken {profiles:?} by step {step}"));
            }
        } else {
            // 2-D and 3-D runs write their fields into the partial directory as they go.
            if !have.is_empty() {
                return Err(format!(
                    "`profiles` holds macro steps {have:?}, but a {}-D run keeps its fields as files",
                    s.geometry().lattice.dim()
                ));
            }
            if let Some(p) = profiles.iter().find(|p| !dir.join(format!("field_{p}.csv")).is_file()) {
                return Err(format!("field_{p}.csv, taken before step {step}, is missing from {}", dir.display()));
            }
        }
        for (k, (_, atoms, points)) in self.profiles.iter().enumerate() {
            if atoms.len() != e.profile_atoms || points.len() != e.profile_points {
                return Err(format!(
                    "`profiles[{k}]` has {} atoms and {} PD points where the scene's run has {} and {}",
                    atoms.len(),
                    points.len(),
                    e.profile_atoms,
                    e.profile_points
                ));
            }
        }
        length("atom_x", self.atom_x.len(), 3 * e.atoms)?;
        length("atom_v", self.atom_v.len(), 3 * e.atoms)?;
        if !(self.loop_seconds.is_finite() && self.loop_seconds >= 0.0) {
            return Err(format!("`loop_seconds` is {}", self.loop_seconds));
        }
        self.zone_mismatch(e.zone, step)?;
        self.side_mismatch(e.side, per_macro)
    }

    fn zone_mismatch(&self, fresh: &ZoneState, step: u64) -> Result<(), String> {
        let z = &self.zone;
        let n = fresh.cells.len();
        length("zone.cells", z.cells.len(), n)?;
        let sizes: Vec<usize> = fresh.cells.iter().map(|c| c.mass.len()).collect();
        for (c, (cell, want)) in z.cells.iter().zip(&fresh.cells).enumerate() {
            if cell.dim != want.dim || cell.mass != want.mass || cell.total_mass != want.total_mass {
                return Err(format!("`zone.cells[{c}]` is not the scene's cell {c} (its dimension, atoms or masses differ)"));
            }
            length(&format!("zone.cells[{c}].s"), cell.s.len(), sizes[c])?;
            length(&format!("zone.cells[{c}].s_dot"), cell.s_dot.len(), sizes[c])?;
        }
        for (name, arrays) in [("x_now", &z.x_now), ("v_now", &z.v_now), ("x_next", &z.x_next), ("f_now", &z.f_now)] {
            length(&format!("zone.{name}"), arrays.len(), n)?;
            for (c, a) in arrays.iter().enumerate() {
                length(&format!("zone.{name}[{c}]"), a.len(), sizes[c])?;
            }
        }
        length("zone.acc", z.acc.len(), n)?;
        if let Some(c) = (0..n).find(|&c| !z.acc[c].s.is_empty() && z.acc[c].s.len() != sizes[c]) {
            return Err(format!("`zone.acc[{c}].s` has {} entries where cell {c} has {} atoms", z.acc[c].s.len(), sizes[c]));
        }
        if !z.gears.is_empty() {
            length("zone.gears", z.gears.len(), n)?;
            if let Some(c) = (0..n).find(|&c| z.gears[c].as_ref().is_some_and(|g| !g.fits(sizes[c]))) {
                return Err(format!("`zone.gears[{c}]` is not the gear of cell {c}'s {} atoms", sizes[c]));
            }
        }
        if let Some((CellId(c), k, _)) = z.external.iter().find(|(c, k, _)| c.0 >= n || *k >= sizes[c.0]) {
            return Err(format!("`zone.external` names atom {k} of cell {c}, which the zone does not have"));
        }
        length("zone.pad_x", z.pad_x.len(), fresh.pad_x.len())?;
        length("zone.pad_x_now", z.pad_x_now.len(), fresh.pad_x.len())?;
        if z.last_step != Some(step as i64) {
            let last = z.last_step.map_or("null".to_string(), |n| n.to_string());
            return Err(format!("`zone.last_step` is {last} where a checkpoint at step {step} has {step}"));
        }
        if !(z.seconds.is_finite() && z.seconds >= 0.0) {
            return Err(format!("`zone.seconds` is {}", z.seconds));
        }
        Ok(())
    }

    fn side_mismatch(&self, fresh: &MacroState, per_macro: u64) -> Result<(), String> {
        let m = &self.side;
        let points = fresh.u.len();
        for (name, a) in [("u", &m.u), ("v", &m.v), ("force", &m.force), ("u_now", &m.u_now), ("v_now", &m.v_now)] {
            length(&format!("side.{name}"), a.len(), points)?;
        }
        length("side.fast", m.fast.len(), fresh.fast.len())?;
        if m.lag > per_macro {
            return Err(format!("`side.lag` is {} MD steps, more than a macro step ({per_macro})", m.lag));
        }
        Ok(())
    }
}
