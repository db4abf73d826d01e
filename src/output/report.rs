//! The parts of a run directory every mode writes the same way (docs/design.md section 6): the
//! energy table and plot, and 1-D profile plots (the summary is [`super::summary`]).

use anyhow::Result;

use super::plot::{line_plot, Axes, Series};
use super::RunDir;
use crate::scene::Geometry;

/// Energies (eV, kinetic + potential above the perfect lattice) of A, T and M at one time, and
/// A's kinetic energy alone.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct EnergySample {
    pub t: f64,
    pub regions: [f64; 3],
    /// KE_A (eV): the gauge of what is left in A that is quadratic in the motion. A per-atom
    /// potential energy is not: a many-body (EAM) or longer-range potential's pe/atom has terms
    /// linear in the displacements (φ′ ≠ 0 at the neighbour shells) that cancel over the whole
    /// body only, so E_A of a region can be negative. NaN in samples of checkpoints that
    /// predate it.
    #[serde(default = "not_recorded")]
    pub kinetic_atomistic: f64,
}

fn not_recorded() -> f64 {
    f64::NAN
}

impl EnergySample {
    pub fn total(&self) -> f64 {
        self.regions.iter().sum()
    }
}

/// `energy.csv` and `energy.png`: the region energies against time, their total, and with an
/// absorber the energy it has taken out (`absorbed`, cumulative at each sample: then the CSV
/// gains `E_absorbed_eV`, and E_total + E_absorbed is the balance that must stay at E(0)); the
/// CSV's last column is A's kinetic energy `KE_atomistic_eV` (the quadratic gauge of
/// [`EnergySample::kinetic_atomistic`]).
/// Regions with no energy at any sample (a pure-PD run has no A or T) are left out of the plot,
/// not drawn as a line at zero.
pub fn write_energy(dir: &RunDir, title: &str, samples: &[EnergySample], absorbed: Option<&[f64]>) -> Result<()> {
    let mut header = vec!["t_ps", "E_atomistic_eV", "E_transition_eV", "E_macro_eV", "E_total_eV"];
    if absorbed.is_some() {
        header.push("E_absorbed_eV");
    }
    header.push("KE_atomistic_eV");
    dir.write_csv(
        "energy.csv",
        &header,
        samples.iter().enumerate().map(|(k, s)| {
            let mut row = vec![s.t, s.regions[0], s.regions[1], s.regions[2], s.total()];
            row.extend(absorbed.map(|a| a[k]));
            row.push(s.kinetic_atomistic);
            row
        }),
    )?;
    let e0 = samples.first().map_or(1.0, EnergySample::total);
    let names = ["A (atomistic)", "T (transition)", "M (macro)"];
    let mut series: Vec<Series> = (0..3)
        .filter(|&r| samples.iter().any(|s| s.regions[r] != 0.0))
        .map(|r| Series::new(format!("E in {} / E0", names[r]), samples.iter().map(|s| (s.t, s.regions[r] / e0)).collect()))
        .collect();
    series.push(Series::new("E total / E0", samples.iter().map(|s| (s.t, s.total() / e0)).collect()));
    if let Some(a) = absorbed {
        series.push(Series::new("absorbed / E0", samples.iter().zip(a).map(|(s, a)| (s.t, a / e0)).collect()));
    }
    line_plot(&dir.path("energy.png"), &Axes { title, x: "t (ps)", y: "E / E(0)", marks: &[] }, &series)
}

/// `profiles.png`: u(x) at each output macro step (labelled in ps), with the region boundaries
/// marked.
pub fn plot_profiles(dir: &RunDir, title: &str, geometry: &Geometry, macro_step: f64, profiles: &[(u64, Vec<(f64, f64)>)]) -> Result<()> {
    if profiles.is_empty() {
        return Ok(());
    }
    let series: Vec<Series> = profiles
        .iter()
        .map(|(step, p)| Series::new(format!("t = {} ps", (*step as f64 * macro_step * 1e6).round() / 1e6), p.clone()))
        .collect();
    let marks = region_marks(geometry);
    line_plot(&dir.path("profiles.png"), &Axes { title, x: "x (Å)", y: "u (Å)", marks: &marks }, &series)
}

/// The A | T and T | M boundaries along x, labelled (1-D; none in a pure-PD scene).
pub fn region_marks(geometry: &Geometry) -> Vec<(f64, String)> {
    let a0 = geometry.lattice.a0;
    let (a, t) = (geometry.atomistic_box.1[0], geometry.inner_box.1[0]);
    [(a, "A | T"), (t, "T | M")].iter().filter(|m| m.0 > 0).map(|&(n, label)| ((n as f64 - 0.5) * a0, label.to_string())).collect()
}

/// Progress of a long run: a bar on a terminal; in a batch job (standard error not a terminal,
/// e.g. a cluster job's output file) a line every [`BATCH_PERCENT`] % with the rate and the
/// time left; nothing when `show` is false (`--quiet`).
pub struct Progress {
    bar: indicatif::ProgressBar,
    batch: Option<Batch>,
}

/// Percent of the run between two progress lines in a batch job.
pub const BATCH_PERCENT: u64 = 5;

struct Batch {
    label: String,
    unit: String,
    total: u64,
    start: std::time::Instant,
    /// Position at the first update (a resumed run's rate counts from there).
    first: Option<u64>,
    next_percent: u64,
}

impl Progress {
    pub fn set_position(&mut self, pos: u64) {
        self.bar.set_position(pos);
        let Some(b) = self.batch.as_mut() else { return };
        let first = *b.first.get_or_insert(pos);
        let percent = (100 * pos) / b.total.max(1);
        if percent < b.next_percent || pos == first {
            return;
        }
        b.next_percent = (percent / BATCH_PERCENT + 1) * BATCH_PERCENT;
        let seconds = b.start.elapsed().as_secs_f64();
        let rate = (pos - first) as f64 / seconds.max(1e-9);
        let left = b.total.saturating_sub(pos) as f64 / rate.max(1e-9);
        eprintln!("{}: {percent:>3} % ({pos}/{} {}), {rate:.0} {}/s, {left:.0} s left", b.label, b.total, b.unit, b.unit);
    }

    pub fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
    }
}

/// The progress of a run of `total` steps (see [`Progress`]).
pub fn progress_bar(total: u64, show: bool, prefix: String, unit: &str) -> Progress {
    use std::io::IsTerminal;
    if !show || !std::io::stderr().is_terminal() {
        let batch = show.then(|| Batch {
            label: prefix,
            unit: unit.to_string(),
            total,
            start: std::time::Instant::now(),
            first: None,
            next_percent: 0,
        });
        return Progress { bar: indicatif::ProgressBar::hidden(), batch };
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!("{{prefix}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{per_sec}}, ETA {{eta}}"))
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(prefix);
    Progress { bar, batch: None }
}
