//! `peribridge stability SCENE`: the per-method stability map (docs/design.md section 5).
//!
//! Two kinds of limit, each measured against its linearised theory:
//! - **the time step**: the largest stable step of LAMMPS's `fix nve` on periodic cells of the
//!   chain and the triangular lattice (theory 2/ω_max of the harmonic lattice,
//!   [`crate::md::stability`]) and of the PD engine's Verlet on the periodic PD chain with
//!   G = 0, 1, 4/3 (theory 2/ω_max of its dispersion relation, [`theory::PdChain`]); and of
//!   the coupled run's macro step and T's MMMD cells (theory: the run's own limit, MD's, and
//!   the multi-rate cells' amplification matrix, [`multirate`]);
//! - **the strain**: the growth rate of a seeded perturbation under a held uniaxial strain, for
//!   LAMMPS (the reference) and the PD chain, against √(−ω²_min) of the linearised dynamics at
//!   that strain, and the strain where growth starts against where the theory loses stability
//!   (the chain's phonons and the Cauchy–Born acoustic tensor's strong ellipticity).
//!
//! Growth is measured, not blow-ups ([`probe`]); an unstable point is continued until the
//! blow-up guard trips, and its row carries the guard's diagnosis.

pub mod coupled;
pub mod md_cell;
pub mod multirate;
pub mod pd_cell;
pub mod probe;
pub mod report;
pub mod theory;

use std::path::PathBuf;

use anyhow::Result;

use crate::error::InputError;
use crate::lattice::{Lattice, LatticeKind};
use crate::material::{AnalyticPotential, PairPotential};
use crate::md::stability::omega_max;
use crate::peridynamics::{CauchyBorn, Influence};
use crate::scene::{Scene, TransitionIntegrator};
use md_cell::LammpsCell;
use pd_cell::{PdChainCell, PdSettings};
use probe::{growth_rate, largest_stable_step, Growth, Probe};
use report::GrowthPanel;
use theory::{acoustic_min, cell_phonons, chain_modulus, onset, phonons, uniaxial, Axis, PdChain};

/// Options of the command.
#[derive(Debug, Clone)]
pub struct Options {
    /// Directory for stability.csv and stability.png.
    pub out: PathBuf,
    /// A line per measurement on stderr.
    pub progress: bool,
}

/// One row of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub method: String,
    pub quantity: &'static str,
    /// The held strain (0 for time steps).
    pub strain: f64,
    pub unit: &'static str,
    pub measured: Option<f64>,
    pub theory: Option<f64>,
    /// The guard's diagnosis of an unstable point, or how the number was found.
    pub diagnosis: String,
}

/// Atoms of the periodic MD chain: 48, so that its modes are the theory's Brillouin-zone grid
/// ([`crate::md::stability`]), the zone edge among them.
pub const MD_CHAIN: usize = 48;
/// The triangular cell: 12 × 12 (an even number of rows; the M points lie on its k grid).
pub const MD_TRIANGLE: [usize; 2] = [12, 12];
/// Points of the periodic PD chain: its longest wave, kh = 2π/64, resolves the slowest
/// unstable stabilised mode of the map's strains (kh ≈ √(2|E_t|/G E0) ≥ 0.14).
pub const PD_POINTS: usize = 64;
/// The held strains, as multiples of the theory's ε_c of each lattice.
pub const STRAINS: [f64; 9] = [0.8, 0.95, 0.99, 1.01, 1.02, 1.05, 1.1, 1.2, 1.35];
/// The PD chain's stabilisations.
pub const G_VALUES: [f64; 3] = [0.0, 1.0, 4.0 / 3.0];

/// What the map needs of a scene: its analytic potential and the PD chain it builds.
struct Setup<'a> {
    scene: &'a Scene,
    analytic: AnalyticPotential,
    chain: Lattice,
    triangle: Lattice,
    mass: f64,
    cell: usize,
    horizon: f64,
}

impl Setup<'_> {
    fn pot(&self) -> Box<dyn PairPotential> {
        self.analytic.build()
    }

    fn pd(&self, g: f64) -> PdChain {
        let h = self.cell as f64 * self.chain.a0;
        let e0 = chain_modulus(self.pot().as_ref(), self.chain.a0, 0.0);
        PdChain { points: PD_POINTS, horizon: (self.horizon + 1e-9).floor() as usize, h, mass: self.cell as f64 * self.mass, e0, g }
    }

    fn pd_cell(&self, g: f64, eps: f64) -> Result<PdChainCell> {
        let settings = PdSettings { horizon: self.horizon, influence: Influence::Constant, stabilization: g };
        PdChainCell::new(self.pot(), &self.chain, self.mass, self.cell, PD_POINTS, settings, eps)
    }
}

/// The scene's inputs to the map, refused (exit 2) when the map cannot be made of them.
fn setup(scene: &Scene) -> Result<Setup<'_>> {
    let analytic = scene.material.analytic.ok_or_else(|| {
        InputError(
            "scene: `material.analytic`: missing; the stability map's theory needs the potential in analytic form (morse or lennard_jones)"
                .into(),
        )
    })?;
    let p = &scene.peridynamics;
    if p.influence != Influence::Constant {
        return Err(InputError(format!(
            "scene: `peridynamics.influence`: {:?} is not accepted here: the PD chain's dispersion relation the map compares with is for constant influence",
            p.influence
        ))
        .into());
    }
    if p.horizon < 1.0 {
        return Err(
            InputError(format!("scene: `peridynamics.horizon`: {} is not accepted here: at least one PD spacing", p.horizon)).into()
        );
    }
    let a0 = scene.lattice.a0;
    Ok(Setup {
        scene,
        analytic,
        chain: Lattice::new(LatticeKind::Chain, a0),
        triangle: Lattice::new(LatticeKind::Triangular, a0),
        mass: scene.mass(),
        cell: scene.regions.cell.first().copied().unwrap_or(1),
        horizon: p.horizon,
    })
}

/// Everything the map measured: its rows, and the growth rates against strain as plotted.
pub struct Map {
    pub rows: Vec<Row>,
    pub growth: Vec<GrowthPanel>,
}

/// Builds the map of `scene` and writes `stability.csv` and `stability.png` into `opts.out`.
pub fn run(scene: &Scene, opts: &Options) -> Result<Map> {
    let s = setup(scene)?;
    check_potential(scene)?;
    if opts.out.exists() && !opts.out.is_dir() {
        return Err(InputError(format!("--out: {} is not a directory", opts.out.display())).into());
    }
    // A directory the map could not be written into is refused before the minute of work: the
    // nearest existing ancestor must be a directory, and writable.
    let ancestor = opts.out.ancestors().find(|a| a.as_os_str().is_empty() || a.exists()).map(|a| {
        if a.as_os_str().is_empty() {
            std::path::Path::new(".")
        } else {
            a
        }
    });
    match ancestor {
        Some(a) if a.is_dir() && !a.metadata().map(|m| m.permissions().readonly()).unwrap_or(true) => {}
        _ => {
            return Err(InputError(format!(
                "--out: {} cannot be created: {} is not a writable directory",
                opts.out.display(),
                ancestor.map_or_else(|| "its parent".into(), |a| a.display().to_string())
            ))
            .into())
        }
    }
    let say = |line: String| {
        if opts.progress {
            eprintln!("stability: {line}");
        }
    };
    let mut rows = time_steps(&s, &say)?;
    let mut growth = Vec::new();
    rows.extend(chain_strain(&s, &say, &mut growth)?);
    rows.extend(triangle_strain(&s, &say, &mut growth)?);
    report::write(&opts.out, &s.scene.name, &rows, &growth)?;
    Ok(Map { rows, growth })
}

/// The analytic potential must be the one LAMMPS runs (as for every run mode): bad input else.
fn check_potential(scene: &Scene) -> Result<()> {
    crate::material::check::check_against_lammps(&scene.crystal()).map_err(InputError::from)?;
    Ok(())
}

fn ratio(measured: Option<f64>, theory: Option<f64>) -> Option<f64> {
    match (measured, theory) {
        (Some(m), Some(t)) if t != 0.0 => Some(m / t),
        _ => None,
    }
}

/// The largest stable step of each method against its 2/ω_max.
fn time_steps(s: &Setup, say: &dyn Fn(String)) -> Result<Vec<Row>> {
    let pot = s.pot();
    let mut rows = Vec::new();
    let mut push = |method: String, probe: &mut dyn Probe, theory: f64, how: &str| -> Result<()> {
        let limit = largest_stable_step(probe, theory)?;
        say(format!("{method}: largest stable step {:.6} ps (theory {theory:.6} ps)", limit.stable));
        rows.push(Row {
            method,
            quantity: "largest stable step",
            strain: 0.0,
            unit: "ps",
            measured: Some(limit.stable),
            theory: Some(theory),
            diagnosis: format!("{how}; unstable at {:.6} ps: {}", limit.unstable, limit.diagnosis),
        });
        Ok(())
    };
    for (lattice, counts) in [(&s.chain, [MD_CHAIN, 1]), (&s.triangle, MD_TRIANGLE)] {
        let theory = 2.0 / omega_max(lattice, pot.as_ref(), s.mass);
        let mut cell = LammpsCell::new(s.scene, lattice, counts, Axis::X, 0.0)?;
        let name = format!("MD LAMMPS fix nve {} {}x{}", lattice_name(lattice), counts[0], counts[1]);
        push(name, &mut cell, theory, "theory 2/omega_max of the harmonic lattice")?;
    }
    for g in G_VALUES {
        let theory = s.pd(g).stable_step();
        let mut cell = s.pd_cell(g, 0.0)?;
        push(pd_name(s, g), &mut cell, theory, "theory 2/omega_max of the PD chain's dispersion relation")?;
    }
    if s.scene.is_pure_pd() || s.scene.geometry().lattice.dim() != 1 {
        let why = if s.scene.is_pure_pd() {
            format!("not measured: {} has no atoms (pure PD); its limits are the PD chain rows'", s.scene.name)
        } else {
            format!("not measured: {} is a 2-D coupled scene; 2-D coupled runs are not mapped yet", s.scene.name)
        };
        for method in ["coupled run (macro step)", "MMMD cells (MD step)"] {
            rows.push(Row {
                method: method.into(),
                quantity: "largest stable step",
                strain: 0.0,
                unit: "ps",
                measured: None,
                theory: None,
                diagnosis: why.clone(),
            });
        }
    } else {
        rows.push(coupled::macro_step_limit(s.scene, say)?);
        let md_limit = 2.0 / omega_max(&s.chain, pot.as_ref(), s.mass);
        let springs = multirate::chain_springs(pot.as_ref(), s.chain.a0, s.mass);
        for scheme in coupled::CELL_SCHEMES {
            let theory = cell_theory(s, &springs, md_limit, scheme)?;
            rows.push(coupled::cell_step_limit(s.scene, md_limit, theory, scheme, say)?);
        }
    }
    Ok(rows)
}

/// The linear theory of T's cells on `scheme` (`multirate`): one rate, A's MD limit (the cells
/// then move atom by atom); multi-rate impulse, the edge of ρ ≤ 1 of the amplification matrix
/// over the infinite chain's wavenumbers; multi-rate Gear, the onset of its period-doubling
/// instability (Gear's predictor–corrector has ρ > 1 at every step, by a high power of Δt, so that ρ ≤ 1
/// holds only far below; both are said in the row).
fn cell_theory(s: &Setup, springs: &[f64], md_limit: f64, scheme: (&str, [u32; 3], TransitionIntegrator)) -> Result<(f64, String)> {
    let (_, k, integrator) = scheme;
    if k == [1, 1, 1] {
        return Ok((md_limit, "one-rate cells move atom by atom so their limit is MD's 2/omega_max".into()));
    }
    let sc = multirate::Scheme { atoms: s.cell, steps: k.map(|k| k as usize), integrator };
    let e = sc.edges(springs);
    let ratio = |x: f64| x / e.md_limit;
    match (integrator, e.strict, e.period_doubling) {
        (TransitionIntegrator::Impulse, Some(strict), pd) => Ok((
            strict,
            format!(
                "the amplification matrix of one period over the infinite chain of cells (multirate.rs): rho <= 1 up to {:.6} of 2/omega_max (period doubling of the cells' affine mode at {})",
                ratio(strict),
                pd.map_or("none".into(), |p| format!("{:.6}", ratio(p)))
            ),
        )),
        (TransitionIntegrator::Gear, strict, Some(pd)) => Ok((
            pd,
            format!(
                "the amplification matrix of one period over the infinite chain of cells (multirate.rs): onset of the period doubling of the cells' affine mode at {:.6} of 2/omega_max; below it only Gear's own weak growth (rho - 1 of high order in dt: 5e-3 per period just below; rho <= 1 + 1e-6 only up to {})",
                ratio(pd),
                strict.map_or("none".into(), |x| format!("{:.6}", ratio(x)))
            ),
        )),
        _ => anyhow::bail!("no linear limit of the cells' scheme {k:?} {integrator:?} below 1.3 times 2/omega_max"),
    }
}

fn lattice_name(l: &Lattice) -> &'static str {
    match l.kind {
        LatticeKind::Chain => "chain",
        _ => "triangular",
    }
}

fn pd_name(s: &Setup, g: f64) -> String {
    format!("PD chain G={} (h={}a0 delta={}h)", g_label(g), s.cell, s.horizon)
}

fn g_label(g: f64) -> String {
    if (g - 4.0 / 3.0).abs() < 1e-9 {
        "4/3".into()
    } else {
        format!("{g}")
    }
}

/// Time over which the MD cells' growth is followed (ps), and how long an unstable one is
/// continued for the guard. The closest unstable strain, 1.01 ε_c, grows at ~3 ps⁻¹ for the
/// Morse chain: eight e-folds in 3 ps.
const MD_DURATION: f64 = 20.0;
const MD_GUARD: f64 = 40.0;
/// The PD chain's: its stabilised growth is slow (|E_t|/√(G E0 ρ h²), docs/sweep.md), 0.008 ps⁻¹
/// at 1.01 ε_c with G = 4/3: sixteen e-folds in 2000 ps.
const PD_DURATION: f64 = 2000.0;
const PD_GUARD: f64 = 5000.0;

/// One measured growth rate as a row.
fn growth_row(method: &str, eps: f64, g: &Growth, theory: f64) -> Row {
    Row {
        method: method.into(),
        quantity: "growth rate",
        strain: eps,
        unit: "1/ps",
        measured: Some(g.rate),
        theory: Some(theory),
        diagnosis: match &g.diagnosis {
            Some(d) => format!("fastest mode k = {:.4} 1/A; {d}", crate::lattice::norm(g.k)),
            None => "stable: the seeded perturbation did not grow 30-fold (rate: slope of ln RMS u over the run's second half)".into(),
        },
    }
}

/// The measured onset of growth: the bracket between the largest strain that did not grow and
/// the smallest that did (None if all or none grew).
fn bracket(points: &[(f64, bool)]) -> Option<(f64, f64)> {
    let up = points.iter().filter(|p| p.1).map(|p| p.0).fold(f64::INFINITY, f64::min);
    let lo = points.iter().filter(|p| !p.1 && p.0 < up).map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    (up.is_finite() && lo.is_finite()).then_some((lo, up))
}

/// Bisections of a measured bracket (a sixteenth of the map's strain spacing near ε_c: 1e-4
/// for the chain).
const REFINE: usize = 4;

/// The bracket of `coarse` narrowed by [`REFINE`] bisections on whether `grows(ε)`. Growth too
/// slow to be seen within the run (γ < ln 30/20 ps ≈ 0.2 ps⁻¹, 1e-5 above the chain's ε_c)
/// counts as none, so the upper end may lie that much high.
fn refine(coarse: Option<(f64, f64)>, mut grows: impl FnMut(f64) -> Result<bool>) -> Result<Option<(f64, f64)>> {
    let Some((mut lo, mut up)) = coarse else { return Ok(None) };
    for _ in 0..REFINE {
        let mid = 0.5 * (lo + up);
        if grows(mid)? {
            up = mid;
        } else {
            lo = mid;
        }
    }
    Ok(Some((lo, up)))
}

fn onset_row(method: &str, quantity: &'static str, measured: Option<(f64, f64)>, theory: Option<f64>, note: &str) -> Row {
    Row {
        method: method.into(),
        quantity,
        strain: 0.0,
        unit: "strain",
        measured: measured.map(|(lo, up)| 0.5 * (lo + up)),
        theory,
        diagnosis: match measured {
            Some((lo, up)) => format!("bracket: no growth at {lo:.6} and growth at {up:.6}; {note}"),
            None => format!("no bracket among the map's strains; {note}"),
        },
    }
}

/// The chain under held tension: LAMMPS and the PD chain's growth rates against the
/// linearised theory, and the onsets against ε_c.
fn chain_strain(s: &Setup, say: &dyn Fn(String), growth: &mut Vec<GrowthPanel>) -> Result<Vec<Row>> {
    let pot = s.pot();
    let a0 = s.chain.a0;
    let modes = md_cell::phases(&s.chain, [MD_CHAIN, 1]);
    let md_rate = |e: f64| cell_phonons(&s.chain, pot.as_ref(), s.mass, Axis::X, e, &modes).growth_rate();
    let eps_c =
        onset(0.5, |e| md_rate(e) == 0.0).ok_or_else(|| anyhow::anyhow!("the chain does not lose stability below a strain of 0.5"))?;
    let strains: Vec<f64> = STRAINS.iter().map(|f| round4(f * eps_c)).collect();
    let mut rows = Vec::new();
    let mut md_panel = GrowthPanel::new("chain: MD (LAMMPS) and PD G=0", Some(eps_c));
    let mut md_points = Vec::new();
    let method = format!("MD LAMMPS fix nve chain {MD_CHAIN}");
    for &eps in &strains {
        let mut cell = LammpsCell::new(s.scene, &s.chain, [MD_CHAIN, 1], Axis::X, eps)?;
        let g = growth_rate(&mut cell, s.scene.time.md_step, 50, MD_DURATION, MD_GUARD)?;
        say(format!("{method} at strain {eps}: growth {:.4} 1/ps (theory {:.4})", g.rate, md_rate(eps)));
        md_points.push((eps, g.unstable));
        md_panel.add_point(&method, eps, g.rate);
        rows.push(growth_row(&method, eps, &g, md_rate(eps)));
    }
    md_panel.add_curve("MD theory", theory_curve(&strains, md_rate));
    let note = match s.analytic {
        AnalyticPotential::Morse { a, r0, .. } if (r0 - a0).abs() < 1e-12 && 2.0 * a0 > pot.cutoff() => {
            format!("nearest-neighbour Morse: ln 2/(a r0) = {:.6}", 2f64.ln() / (a * r0))
        }
        _ => "theory: where the stretched chain's lowest phonon omega^2 crosses 0".into(),
    };
    let grows = |eps: f64| -> Result<bool> {
        let mut cell = LammpsCell::new(s.scene, &s.chain, [MD_CHAIN, 1], Axis::X, eps)?;
        Ok(growth_rate(&mut cell, s.scene.time.md_step, 50, MD_DURATION, 0.0)?.unstable)
    };
    let measured = refine(bracket(&md_points), grows)?;
    rows.push(onset_row(&method, "critical strain", measured, Some(eps_c), &note));

    let mut slow_panel = GrowthPanel::new("chain: PD G=1 and G=4/3", Some(eps_c));
    for g in G_VALUES {
        let theory = s.pd(g);
        let pd_rate = |e: f64| theory.spectrum(chain_modulus(pot.as_ref(), a0, e)).growth_rate();
        let method = pd_name(s, g);
        let mut points = Vec::new();
        let panel = if g == 0.0 { &mut md_panel } else { &mut slow_panel };
        let dt = 0.5 * theory.stable_step();
        for &eps in &strains {
            let mut cell = s.pd_cell(g, eps)?;
            let growth = growth_rate(&mut cell, dt, 1, PD_DURATION, PD_GUARD)?;
            say(format!("{method} at strain {eps}: growth {:.4} 1/ps (theory {:.4})", growth.rate, pd_rate(eps)));
            points.push((eps, growth.unstable));
            panel.add_point(&method, eps, growth.rate);
            rows.push(growth_row(&method, eps, &growth, pd_rate(eps)));
        }
        panel.add_curve(&format!("PD G={} theory", g_label(g)), theory_curve(&strains, pd_rate));
        let pd_onset = onset(0.5, |e| pd_rate(e) == 0.0);
        let grows = |eps: f64| -> Result<bool> { Ok(growth_rate(&mut s.pd_cell(g, eps)?, dt, 1, PD_DURATION, 0.0)?.unstable) };
        let measured = refine(bracket(&points), grows)?;
        let note =
            "theory: where the periodic PD chain's lowest omega^2 crosses 0 (growth slower than 0.002/ps is not seen within 2000 ps)";
        rows.push(onset_row(&method, "critical strain", measured, pd_onset, note));
    }
    growth.push(md_panel);
    growth.push(slow_panel);
    Ok(rows)
}

/// The triangular lattice stretched along a row (x) and across (y): where its Cauchy–Born
/// acoustic tensor loses strong ellipticity (long waves) and where its phonons first go
/// unstable (any wave), and LAMMPS's growth rates either side.
fn triangle_strain(s: &Setup, say: &dyn Fn(String), growth: &mut Vec<GrowthPanel>) -> Result<Vec<Row>> {
    let pot = s.pot();
    let cb = CauchyBorn::new(s.pot(), &s.triangle);
    let mut rows = Vec::new();
    let mut panel = GrowthPanel::new("triangular lattice: MD (LAMMPS)", None);
    let modes = md_cell::phases(&s.triangle, MD_TRIANGLE);
    for axis in [Axis::X, Axis::Y] {
        let rate = |e: f64| cell_phonons(&s.triangle, pot.as_ref(), s.mass, axis, e, &modes).growth_rate();
        let elliptic = onset(0.5, |e| acoustic_min(&cb, &uniaxial(axis, e), 2) > 0.0);
        let phonon = onset(0.5, |e| rate(e) == 0.0);
        let lattice_onset = onset(0.5, |e| phonons(&s.triangle, pot.as_ref(), s.mass, axis, e).growth_rate() == 0.0);
        rows.push(Row {
            method: format!("harmonic triangular lattice stretched {}", axis.name()),
            quantity: "phonon instability strain",
            strain: 0.0,
            unit: "strain",
            measured: None,
            theory: lattice_onset,
            diagnosis: "theory only: the infinite lattice's lowest phonon omega^2 over a 48x48 Brillouin-zone grid crosses 0".into(),
        });
        let method = format!("MD LAMMPS fix nve triangular {}x{} stretched {}", MD_TRIANGLE[0], MD_TRIANGLE[1], axis.name());
        rows.push(Row {
            method: format!("Cauchy-Born triangular stretched {}", axis.name()),
            quantity: "loss of strong ellipticity strain",
            strain: 0.0,
            unit: "strain",
            measured: None,
            theory: elliptic,
            diagnosis: "theory only: min over directions N of the acoustic tensor's smallest eigenvalue crosses 0 (the long-wave limit of the phonons)".into(),
        });
        let Some(reference) = phonon.or(elliptic) else { continue };
        let strains: Vec<f64> = STRAINS.iter().map(|f| round4(f * reference)).collect();
        let mut points = Vec::new();
        for &eps in &strains {
            let mut cell = LammpsCell::new(s.scene, &s.triangle, MD_TRIANGLE, axis, eps)?;
            let g = growth_rate(&mut cell, s.scene.time.md_step, 50, MD_DURATION, MD_GUARD)?;
            say(format!("{method} at strain {eps}: growth {:.4} 1/ps (theory {:.4})", g.rate, rate(eps)));
            points.push((eps, g.unstable));
            panel.add_point(&method, eps, g.rate);
            rows.push(growth_row(&method, eps, &g, rate(eps)));
        }
        panel.add_curve(&format!("theory {}", axis.name()), theory_curve(&strains, rate));
        panel.marks.extend(elliptic.map(|e| (e, format!("ellipticity lost, {}", axis.name()))));
        let note = "theory: where the lowest phonon omega^2 over the cell's own modes crosses 0";
        let grows = |eps: f64| -> Result<bool> {
            let mut cell = LammpsCell::new(s.scene, &s.triangle, MD_TRIANGLE, axis, eps)?;
            Ok(growth_rate(&mut cell, s.scene.time.md_step, 50, MD_DURATION, 0.0)?.unstable)
        };
        let measured = refine(bracket(&points), grows)?;
        rows.push(onset_row(&method, "critical strain", measured, phonon, note));
    }
    growth.push(panel);
    Ok(rows)
}

/// The theory on a fine grid across the measured strains.
fn theory_curve(strains: &[f64], rate: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let (lo, hi) = (strains[0], strains[strains.len() - 1]);
    (0..=200).map(|k| lo + (hi - lo) * k as f64 / 200.0).map(|e| (e, rate(e))).collect()
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}
