//! `summary.json`, the last file of every run directory (docs/design.md section 6): what ran (the
//! mode and the scene), on what (peribridge's and LAMMPS's versions, the machine), the regions'
//! sizes and the run's metrics (section 4). Coupled, pure-PD and baseline runs write it; `compare`
//! adds the macro error to it; `sweep`, `rk`, `stability`, `bench` and the command line read it
//! back as a [`Summary`].
//!
//! The file's keys are in alphabetical order at every level, the scene's included: it is written
//! through a [`serde_json::Value`], whose maps keep their keys sorted. A metric that only some
//! runs have is absent from the others' summaries; ε_res, `residual_energy`, is null in pure PD.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::RunDir;
use crate::error::InputError;
use crate::lammps::BuildInfo;
use crate::scene::{Dispersion, Geometry, Region, Scene};

/// The file's name in a run directory.
pub const FILE: &str = "summary.json";

/// The largest `summary.json` read (bytes).
const MAX_BYTES: u64 = 1 << 26;

/// A run's summary.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// The command that wrote it.
    pub mode: Mode,
    /// The scene as it ran (a resumed run's: the one its checkpoint stored).
    pub scene: Scene,
    /// peribridge's and LAMMPS's.
    pub versions: Versions,
    /// Where it ran.
    pub machine: Machine,
    /// The scene's lattice sites in A, T and M.
    pub regions: Regions,
    /// What the run measured.
    pub metrics: Metrics,
}

/// Which command wrote the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// `peribridge run` of a scene with atoms.
    Coupled,
    /// `peribridge run` of a scene without atoms: the PD engine alone.
    PurePd,
    /// `peribridge baseline`: the whole domain atomistic in LAMMPS.
    Baseline,
}

/// The mode's word in `summary.json` (`pure_pd`).
impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Mode::Coupled => "coupled",
            Mode::PurePd => "pure_pd",
            Mode::Baseline => "baseline",
        })
    }
}

/// What the run was made with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Versions {
    /// peribridge's version (Cargo's).
    pub peribridge: String,
    /// The LAMMPS library the run loaded.
    pub lammps: BuildInfo,
}

/// The machine the run ran on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// `/etc/hostname` (empty where there is none).
    pub host: String,
    /// Threads the machine offers this process (`available_parallelism`).
    pub cores: usize,
    /// Rust's name of the operating system (`linux`).
    pub os: String,
}

impl Machine {
    /// This machine.
    pub fn this() -> Machine {
        Machine {
            host: std::fs::read_to_string("/etc/hostname").map(|s| s.trim().to_string()).unwrap_or_default(),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            os: std::env::consts::OS.to_string(),
        }
    }
}

/// The scene's lattice sites in each region (a baseline's atoms are all of them, counted in the
/// regions a coupled run gives them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Regions {
    /// Sites in A.
    pub atomistic_atoms: usize,
    /// Sites in T (its filter cells included).
    pub transition_atoms: usize,
    /// Sites in M.
    pub macro_atoms: usize,
}

impl Regions {
    /// Every site of the domain.
    pub fn total(&self) -> usize {
        self.atomistic_atoms + self.transition_atoms + self.macro_atoms
    }
}

/// A run's figures. E(0) is the initial total energy (kinetic plus potential above the perfect
/// lattice); times are wall seconds, the stepping's over the whole run (a resumed run's earlier
/// part included), the command's and the sampling's of this process alone.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Largest |E(t) − E(0)| / E(0) over the energy samples (under a `[load]`, its work
    /// included).
    pub energy_drift: f64,
    /// Coupled: largest |E(t) + E_absorbed(t) − E(0) − W(t)| / E(0), the energy the absorber took
    /// out counted back in and a load's work W out (then over the larger of E(0) and max |W|);
    /// absent under a load's damping, whose take no term counts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy_balance: Option<f64>,
    /// Coupled: the energy the absorber took out by the end, over E(0) (0 without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub absorbed_energy: Option<f64>,
    /// Coupled, with a `[load]`: the work the load did on M by the end (eV), counted in
    /// `energy_balance`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load_work_ev: Option<f64>,
    /// With a `[load]`: the displacement gradient H_A of A's atoms at the end (rows by
    /// component), fitted in least squares (`diagnostics::displacement_gradient`): what of the
    /// applied gradient reached the atoms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub atomistic_gradient: Option<Vec<Vec<f64>>>,
    /// With a `[load]`: the Cauchy stress of A's atoms at the end (eV/Å^dim, rows by
    /// component), from LAMMPS's per-atom virial at their positions
    /// (`md::load::atomistic_stress`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub atomistic_stress: Option<Vec<Vec<f64>>>,
    /// Coupled: the mass (g/mol) of LAMMPS's atom types 1, 2, … (the dumps' `type`): the 2-D
    /// seam's atoms carry their lumped masses.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub type_masses_g_per_mol: Option<Vec<f64>>,
    /// Coupled: E_A, E_T, E_M at the end over E(0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_energy_fractions: Option<[f64; 3]>,
    /// E(0) (eV); none if the run took no sample.
    pub initial_energy_ev: Option<f64>,
    /// Coupled and pure PD: M's stable macro step 2/ω_max (ps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stable_macro_step: Option<f64>,
    /// Coupled: |total momentum of atoms and M's points| over Σ m |v|, at the end (0 at rest).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub momentum_relative: Option<f64>,
    /// The whole command (s, this process).
    pub wall_seconds: f64,
    /// Coupled and baseline: MD steps Δt_a of the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub md_steps: Option<u64>,
    /// Coupled and baseline: the stepping time (LAMMPS's `run`s and the callback in them) per
    /// MD step (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seconds_per_md_step: Option<f64>,
    /// LAMMPS's share of the stepping (s; 0 in pure PD).
    pub lammps_seconds: f64,
    /// The coupler's share of the stepping (s): the `fix external` callback (T, M, the join);
    /// pure PD's whole stepping; 0 in a baseline.
    pub coupler_seconds: f64,
    /// Coupled and baseline: the loop between LAMMPS's `run`s (s, this process): gathers,
    /// guards, samples, outputs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sampling_seconds: Option<f64>,
    /// Pure PD: the PD body's points.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pd_points: Option<usize>,
    /// Pure PD: the PD body's bonds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pd_bonds: Option<usize>,
    /// Pure PD: macro steps Δt_m of the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub macro_steps: Option<u64>,
    /// Pure PD: the stepping time per point and macro step (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seconds_per_point_step: Option<f64>,
    /// ε_res = E_A / E(0) at the end of the run: the energy left in A (none in pure PD, which
    /// has no A).
    pub residual_energy: Option<f64>,
    /// Coupled and baseline: the residuals at `output.residual_times` and in the kinetic gauge.
    #[serde(flatten)]
    pub residuals: Option<Residuals>,
    /// 1-D with a gaussian pulse and an analytic potential: the wave speed measured from the
    /// displacement centroid's slope while the pulse crosses the chain (Å/ps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wave_speed: Option<f64>,
    /// 1-D with an analytic potential: the chain's long-wave speed a0 √(Σ_n n² φ''(n a0)/m)
    /// (Å/ps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wave_speed_analytic: Option<f64>,
    /// Coupled on several ranks: what crossed between them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mpi: Option<Mpi>,
    /// Coupled 2-D: how M put the atoms' dispersion back, default or not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dispersion: Option<Dispersion>,
    /// After `compare`: e_M = ‖u_M − ū_MD‖₂ / ‖ū_MD‖₂ at each common output macro step; none
    /// where the baseline's M is at rest (undefined).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub macro_error: Option<BTreeMap<u64, Option<f64>>>,
    /// After `compare`: the baseline run directory e_M was taken against, as given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub macro_error_baseline: Option<PathBuf>,
}

impl Metrics {
    /// ε_res at `t` (ps), one of the run's `output.residual_times`.
    pub fn residual_energy_at(&self, t: f64) -> Option<f64> {
        self.residuals.as_ref().and_then(|r| r.residual_energy_at.at(t))
    }
}

/// The energy left in A besides ε_res at the end (docs/design.md section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Residuals {
    /// ε_res at each `output.residual_times`.
    pub residual_energy_at: ByTime,
    /// 2 KE_A / E(0) at the end: the residual in a gauge quadratic in the motion, ≥ 0 for any
    /// potential; none where the samples do not hold KE_A (those of older checkpoints).
    pub residual_kinetic_energy: Option<f64>,
    /// 2 KE_A / E(0) at each `output.residual_times`.
    pub residual_kinetic_energy_at: ByTime,
}

/// A figure at each of a run's times, keyed by the time in ps as the scene gives it (`30`,
/// `12.5`); none where the run has no sample.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ByTime(BTreeMap<String, Option<f64>>);

impl ByTime {
    /// `f` at each of `times` (ps).
    pub fn of(times: &[f64], f: impl Fn(f64) -> Option<f64>) -> ByTime {
        ByTime(times.iter().map(|&t| (key(t), f(t))).collect())
    }

    /// The figure at `t` (ps), if the run has it there.
    pub fn at(&self, t: f64) -> Option<f64> {
        self.0.get(&key(t)).copied().flatten()
    }
}

fn key(t: f64) -> String {
    format!("{t}")
}

/// What crossed between the ranks of a coupled run (`coupling::ranks`), per call of the
/// callback (one per MD step); all 0 for nothing crossed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Mpi {
    /// MPI ranks of the job.
    pub ranks: usize,
    /// Doubles sent to rank 0 and back, all ranks together.
    pub doubles_per_step: f64,
    /// The same in bytes.
    pub bytes_per_step: f64,
    /// Point-to-point messages, all ranks together.
    pub messages_per_step: f64,
    /// Wall seconds rank 0 spent in the exchange, its zone step excluded (s, this process).
    pub exchange_seconds_rank0: f64,
}

impl Summary {
    /// The summary of a run of `scene` in `mode` on this machine, with LAMMPS `lammps`.
    pub fn new(mode: Mode, scene: &Scene, geometry: &Geometry, lammps: BuildInfo, metrics: Metrics) -> Summary {
        let counts = geometry.region_counts();
        Summary {
            mode,
            scene: scene.clone(),
            versions: Versions { peribridge: env!("CARGO_PKG_VERSION").to_string(), lammps },
            machine: Machine::this(),
            regions: Regions {
                atomistic_atoms: counts[Region::Atomistic as usize],
                transition_atoms: counts[Region::Transition as usize],
                macro_atoms: counts[Region::Macro as usize],
            },
            metrics,
        }
    }

    /// The text of `summary.json`: pretty JSON, keys sorted (module doc), a line break at the end.
    pub fn to_json(&self) -> Result<String> {
        Ok(serde_json::to_string_pretty(&serde_json::to_value(self)?)? + "\n")
    }

    /// Writes `summary.json` into the run directory being written.
    pub fn write(&self, dir: &RunDir) -> Result<()> {
        dir.write_text(FILE, &self.to_json()?)
    }

    /// Replaces the `summary.json` of the finished run `dir` by this one (atomically).
    pub fn rewrite(&self, dir: &Path) -> Result<()> {
        crate::files::write_atomic(&dir.join(FILE), &self.to_json()?)
    }

    /// The summary of the run directory `dir`; a directory without a readable one is bad input
    /// (exit 2), naming the file.
    pub fn read(dir: &Path) -> Result<Summary> {
        let path = dir.join(FILE);
        let bad = |why: String| -> anyhow::Error {
            InputError(format!("{}: {why} (name a run directory peribridge wrote)", path.display())).into()
        };
        let bytes = crate::scene::read_regular(&path, MAX_BYTES).map_err(|e| bad(format!("cannot be read: {e}")))?;
        serde_json::from_slice(&bytes).map_err(|e| bad(format!("is not a run summary: {e}")))
    }
}

/// Whether `dir` holds a `summary.json` that names peribridge as its writer
/// (`versions.peribridge`), of this version's layout or an older one's.
pub fn signed(dir: &Path) -> bool {
    #[derive(Deserialize)]
    struct Signed {
        versions: Writer,
    }
    #[derive(Deserialize)]
    struct Writer {
        peribridge: String,
    }
    let Ok(bytes) = crate::scene::read_regular(&dir.join(FILE), MAX_BYTES) else { return false };
    serde_json::from_slice::<Signed>(&bytes).map(|s| s.versions.peribridge).is_ok()
}

/// What a run reports: its directory and its summary.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub dir: PathBuf,
    /// None when the run was only set up (`RunOptions::setup_only`).
    summary: Option<Summary>,
}

impl Outcome {
    /// A finished run.
    pub fn finished(dir: PathBuf, summary: Summary) -> Outcome {
        Outcome { dir, summary: Some(summary) }
    }

    /// A run set up and stopped before its first step (`RunOptions::setup_only`).
    pub fn set_up(dir: PathBuf) -> Outcome {
        Outcome { dir, summary: None }
    }

    /// The finished run's summary.
    pub fn summary(&self) -> Result<&Summary> {
        self.summary.as_ref().ok_or_else(|| anyhow::anyhow!("{}: the run was only set up, and has no summary", self.dir.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A coupled run's summary of `configs/wave1d.toml` with every optional figure.
    fn every_field() -> Summary {
        let scene = Scene::load(Path::new("configs/wave1d.toml")).unwrap();
        let lammps =
            BuildInfo { version: 20250722, has_exceptions: true, has_mpi: true, packages: vec!["MOLECULE".into()], source: "venv".into() };
        let metrics = Metrics {
            energy_drift: 1.25e-5,
            energy_balance: Some(3.5e-6),
            absorbed_energy: Some(0.9731),
            load_work_ev: Some(3.05),
            atomistic_gradient: Some(vec![vec![9.9e-3, -1.4e-7], vec![2.6e-8, 6.1e-5]]),
            atomistic_stress: Some(vec![vec![1.1e-3, 2.0e-9], vec![2.0e-9, 3.6e-4]]),
            type_masses_g_per_mol: Some(vec![26.98, 13.49]),
            final_energy_fractions: Some([3.3e-4, 0.0125, 0.0143]),
            initial_energy_ev: Some(0.0123456789012345),
            stable_macro_step: Some(0.0951),
            momentum_relative: Some(1e-13),
            wall_seconds: 9.5,
            md_steps: Some(50_000),
            seconds_per_md_step: Some(1.7e-4),
            lammps_seconds: 7.1,
            coupler_seconds: 1.4,
            sampling_seconds: Some(0.3),
            pd_points: Some(250),
            pd_bonds: Some(996),
            macro_steps: Some(5000),
            seconds_per_point_step: Some(2e-8),
            residual_energy: Some(-2.5e-7),
            residuals: Some(Residuals {
                residual_energy_at: ByTime::of(&[30.0, 50.0, 12.5], |t| (t < 40.0).then_some(t * 1e-5)),
                residual_kinetic_energy: None,
                residual_kinetic_energy_at: ByTime::of(&[30.0, 50.0], |t| Some(t * 2e-5)),
            }),
            wave_speed: Some(35.21),
            wave_speed_analytic: Some(35.2),
            mpi: Some(Mpi {
                ranks: 2,
                doubles_per_step: 612.0,
                bytes_per_step: 4896.0,
                messages_per_step: 2.0,
                exchange_seconds_rank0: 0.4,
            }),
            dispersion: Some(Dispersion::Lines),
            macro_error: Some(BTreeMap::from([(500, Some(0.0125)), (2250, None), (5000, Some(2.5e-3))])),
            macro_error_baseline: Some("runs/wave1d-baseline".into()),
        };
        Summary::new(Mode::Coupled, &scene, &scene.geometry(), lammps, metrics)
    }

    #[test]
    fn a_summary_reads_back_as_written() {
        let tmp = tempfile::tempdir().unwrap();
        for summary in [every_field(), Summary { mode: Mode::PurePd, metrics: Metrics::default(), ..every_field() }] {
            summary.rewrite(tmp.path()).unwrap();
            let read = Summary::read(tmp.path()).unwrap();
            assert_eq!(read.mode, summary.mode);
            assert_eq!(read.metrics, summary.metrics);
            assert_eq!((&read.versions, &read.machine, read.regions), (&summary.versions, &summary.machine, summary.regions));
            assert_eq!(read.to_json().unwrap(), summary.to_json().unwrap(), "the scene, and the whole file");
            assert!(signed(tmp.path()));
        }
        let read = Summary::read(tmp.path()).unwrap();
        assert_eq!(read.metrics.residuals, None, "absent residuals stay absent");
    }

    #[test]
    fn the_file_keeps_its_keys_sorted_and_leaves_out_what_a_mode_does_not_have() {
        let text = every_field().to_json().unwrap();
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(serde_json::to_string_pretty(&value).unwrap() + "\n", text, "keys in serde_json's sorted order at every level");
        let metrics = &value["metrics"];
        assert_eq!(metrics["residual_kinetic_energy"], serde_json::Value::Null);
        assert!(metrics.as_object().unwrap().contains_key("residual_kinetic_energy"), "a residual without a value is null, not absent");
        assert_eq!(metrics["residual_energy_at"]["12.5"], 1.25e-4);
        assert_eq!(metrics["macro_error"]["2250"], serde_json::Value::Null);
        let keys = |m: &Metrics| serde_json::to_value(m).unwrap().as_object().unwrap().keys().cloned().collect::<Vec<_>>();
        let bare = keys(&Metrics::default());
        assert_eq!(bare, ["coupler_seconds", "energy_drift", "initial_energy_ev", "lammps_seconds", "residual_energy", "wall_seconds"]);
    }

    #[test]
    fn figures_are_found_by_their_time() {
        let at = ByTime::of(&[30.0, 12.5], Some);
        assert_eq!((at.at(30.0), at.at(12.5), at.at(50.0)), (Some(30.0), Some(12.5), None));
        for mode in [Mode::Coupled, Mode::PurePd, Mode::Baseline] {
            assert_eq!(mode.to_string(), serde_json::to_value(mode).unwrap(), "the mode's word is the file's");
        }
    }
}
