//! `peribridge compare RUN BASELINE`: the macro error e_M = ‖u_M − ū_MD‖₂ / ‖ū_MD‖₂ of a run
//! against its pure-MD baseline at every common output step (docs/design.md section 4), ū_MD being
//! the baseline's displacement averaged over the atoms of each PD cell (2-D: both components,
//! over M's points of `field_<step>_macro.csv` against the baseline's `field_<step>.csv`). The result goes into
//! the run's `summary.json` (`metrics.macro_error`, keyed by macro step). Where the baseline's
//! M is still at rest (the wave has not reached it) e_M is a ratio of round-off and is recorded
//! as undefined (null), with the reason printed.

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde_json::json;

use crate::output::read_csv;
use crate::output::summary::{Mode, Summary};
use crate::scene::{FilterKind, LatticeSpec, Scene};

/// Below this fraction of the baseline's largest cell displacement anywhere, the baseline's M
/// counts as at rest and e_M as undefined: at 2250 Δt_m of wave1d M holds 3.5e-10 of the
/// pulse's peak, and e_M would be 785 (the run's 5e-9 Å precursor over the baseline's 2e-12).
pub const AT_REST: f64 = 1e-3;

/// e_M at one macro step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MacroError {
    Defined(f64),
    /// The baseline's M is at rest: its largest cell displacement there, and anywhere (Å).
    AtRest {
        in_m: f64,
        peak: f64,
    },
}

impl MacroError {
    pub fn value(self) -> Option<f64> {
        match self {
            MacroError::Defined(e) => Some(e),
            MacroError::AtRest { .. } => None,
        }
    }
}

impl std::fmt::Display for MacroError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MacroError::Defined(e) => write!(f, "{e:.4e}"),
            MacroError::AtRest { in_m, peak } => {
                write!(f, "undefined: the baseline's M is at rest (|ū| ≤ {in_m:.1e} Å there, below {AT_REST:.0e} of its peak {peak:.2e} Å)")
            }
        }
    }
}

/// e_M at each macro step that both runs wrote.
pub fn macro_errors(run: &Path, baseline: &Path) -> Result<Vec<(u64, MacroError)>> {
    let summary = Summary::read(run)?;
    let base_summary = Summary::read(baseline)?;
    if base_summary.mode != Mode::Baseline {
        bail!(crate::error::InputError(format!(
            "{} is a {:?} run, not a baseline (make one with `peribridge baseline SCENE`)",
            baseline.display(),
            base_summary.mode.to_string()
        )));
    }
    if summary.mode == Mode::Baseline {
        bail!(crate::error::InputError(format!(
            "{} is a baseline itself: compare a coupled or pure-PD run with its baseline",
            run.display()
        )));
    }
    same_physics(&summary, &base_summary).map_err(|what| {
        crate::error::InputError(format!(
            "{} is not a baseline of {}'s scene: {what}. A run and its baseline may differ in what the run models (the transition zone, filter, join, PD), not in the physics",
            baseline.display(),
            run.display()
        ))
    })?;
    let mut out = Vec::new();
    for &step in &summary.scene.output.profiles {
        let (mine, theirs) = (run.join(format!("field_{step}_macro.csv")), baseline.join(format!("field_{step}.csv")));
        if mine.exists() && theirs.exists() {
            out.push((step, field_error(&read_csv(&mine)?.1, &read_csv(&theirs)?.1).with_context(|| format!("macro step {step}"))?));
            continue;
        }
        let (mine, theirs) = (run.join(format!("profile_{step}_macro.csv")), baseline.join(format!("profile_{step}_cells.csv")));
        if !mine.exists() || !theirs.exists() {
            continue;
        }
        out.push((step, macro_error(&read_csv(&mine)?.1, &read_csv(&theirs)?.1).with_context(|| format!("macro step {step}"))?));
    }
    if out.is_empty() {
        bail!(
            "{} and {} have no output step in common (1-D: profile_<step>_macro.csv / profile_<step>_cells.csv; 2-D: field_<step>_macro.csv / field_<step>.csv)",
            run.display(),
            baseline.display()
        );
    }
    Ok(out)
}

/// The scene keys a run shares with its baseline: the lattice, the LAMMPS potential and masses
/// (not the PD's Cauchy–Born source, a modelling choice), the initial condition, the MD step
/// and the domain (its atoms in all). What differs is named.
fn same_physics(run: &Summary, base: &Summary) -> Result<(), String> {
    // A key's value in a scene, as JSON, to compare and to show.
    type Key = fn(&Scene) -> serde_json::Value;
    let keys: [(&str, Key); 8] = [
        // The user's structure by its contents (its digest), not by the path it was read from.
        ("lattice", |s| json!(LatticeSpec { read_data: None, ..s.lattice.clone() })),
        ("material.mass", |s| json!(s.material.mass)),
        ("material.elements", |s| json!(s.material.elements)),
        ("material.masses", |s| json!(s.material.masses)),
        ("material.pair_style", |s| json!(s.material.pair_style)),
        ("material.pair_coeff", |s| json!(s.material.pair_coeff)),
        ("initial", |s| json!(s.initial)),
        ("time.md_step", |s| json!(s.time.md_step)),
    ];
    for (key, at) in keys {
        let (a, b) = (at(&run.scene), at(&base.scene));
        if a != b {
            return Err(format!("scene.{key} differs ({a} against {b})"));
        }
    }
    // The user's LAMMPS commands that change the dynamics (a thermostat on A, and the groups it
    // may use); output commands may differ.
    let physics = |s: &Summary| -> Vec<String> { s.scene.lammps.physics().unwrap_or_default() };
    if physics(run) != physics(base) {
        return Err(format!("the LAMMPS commands that change the dynamics differ ({:?} against {:?})", physics(run), physics(base)));
    }
    if run.regions.total() != base.regions.total() {
        return Err(format!("the domains differ ({} against {} lattice sites)", run.regions.total(), base.regions.total()));
    }
    Ok(())
}

/// e_M over the run's macro points (rows x, u), matched by x to the baseline's cell means
/// (rows x, ū over the whole domain).
fn macro_error(mine: &[Vec<f64>], cells: &[Vec<f64>]) -> Result<MacroError> {
    let (mut num, mut den, mut in_m) = (0.0, 0.0, 0.0f64);
    for row in mine {
        let Some(c) = cells.iter().find(|c| (c[0] - row[0]).abs() < 1e-6) else {
            bail!("macro point at x = {} Å has no baseline cell: were the two runs made from the same scene geometry?", row[0])
        };
        num += (row[1] - c[1]).powi(2);
        den += c[1] * c[1];
        in_m = in_m.max(c[1].abs());
    }
    let peak = cells.iter().fold(0.0f64, |m, c| m.max(c[1].abs()));
    Ok(if in_m < AT_REST * peak { MacroError::AtRest { in_m, peak } } else { MacroError::Defined((num / den).sqrt()) })
}

/// e_M in 2-D: the run's M points (rows X, Y, ux, uy) matched by position to the baseline's
/// cell means (the same columns, every cell), both components.
fn field_error(mine: &[Vec<f64>], cells: &[Vec<f64>]) -> Result<MacroError> {
    let key = |r: &[f64]| ((r[0] * 1e4).round() as i64, (r[1] * 1e4).round() as i64);
    let by_pos: std::collections::HashMap<(i64, i64), &Vec<f64>> = cells.iter().map(|c| (key(c), c)).collect();
    let (mut num, mut den, mut in_m) = (0.0, 0.0, 0.0f64);
    for row in mine {
        let Some(c) = by_pos.get(&key(row)) else {
            bail!("macro point at ({}, {}) Å has no baseline cell: were the two runs made from the same scene geometry?", row[0], row[1])
        };
        num += (row[2] - c[2]).powi(2) + (row[3] - c[3]).powi(2);
        den += c[2] * c[2] + c[3] * c[3];
        in_m = in_m.max(c[2].hypot(c[3]));
    }
    let peak = cells.iter().fold(0.0f64, |m, c| m.max(c[2].hypot(c[3])));
    Ok(if in_m < AT_REST * peak { MacroError::AtRest { in_m, peak } } else { MacroError::Defined((num / den).sqrt()) })
}

/// Computes e_M and records it in the run's summary (rewritten atomically).
pub fn compare(run: &Path, baseline: &Path) -> Result<Vec<(u64, MacroError)>> {
    let errors = macro_errors(run, baseline)?;
    let mut summary = Summary::read(run)?;
    summary.metrics.macro_error = Some(errors.iter().map(|&(step, e)| (step, e.value())).collect());
    summary.metrics.macro_error_baseline = Some(baseline.to_path_buf());
    summary.rewrite(run)?;
    Ok(errors)
}

/// A time in ps as a figure states it: to 1e-6 ps, without trailing zeros.
fn ps(t: f64) -> String {
    format!("{:.6}", t).trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Each run's name in a legend, said in the terms of the method: `pure MD`, `peridynamics
/// alone`, `coupled: absorber`; runs that would read alike get their scene's name too.
fn run_labels(runs: &[(Mode, &Scene)]) -> Vec<String> {
    let say = |&(mode, s): &(Mode, &Scene)| -> String {
        match (mode, s.filter.kind) {
            (Mode::Baseline, _) => "pure MD".into(),
            (Mode::PurePd, _) => "peridynamics alone".into(),
            (Mode::Coupled, FilterKind::Absorber) => "coupled: absorber".into(),
            (Mode::Coupled, FilterKind::Frozen) => "coupled: frozen filter".into(),
            (Mode::Coupled, FilterKind::None) => "coupled: no filter".into(),
        }
    };
    let plain: Vec<String> = runs.iter().map(say).collect();
    plain
        .iter()
        .zip(runs)
        .map(|(l, (_, s))| match plain.iter().filter(|m| *m == l).count() {
            1 => l.clone(),
            _ => format!("{l} ({})", s.name),
        })
        .collect()
}

/// The paper's Fig. 12 for 2-D runs: at each common field step, |u| of every run on the coarse
/// points side by side, and (for two runs) |u₁ − u₂|, on one colour scale, with A's and A ∪ T's
/// rectangles drawn over; `field_<step>.png`.
fn field_overlays(
    out: &Path,
    runs: &[std::path::PathBuf],
    labels: &[String],
    steps: &[u64],
    scene: &Scene,
) -> Result<Vec<std::path::PathBuf>> {
    use crate::output::plot::{field_maps, FieldMap};
    let g = scene.geometry();
    let dt = scene.time.macro_step;
    let frame = |region: crate::scene::Region| -> [f64; 4] {
        let xs = g
            .sites
            .iter()
            .filter(|s| s.region == region || (region == crate::scene::Region::Transition && s.region == crate::scene::Region::Atomistic));
        xs.fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, s| {
            [b[0].min(s.x[0]), b[1].min(s.x[1]), b[2].max(s.x[0]), b[3].max(s.x[1])]
        })
    };
    let frames = [frame(crate::scene::Region::Atomistic), frame(crate::scene::Region::Transition)];
    let cell = scene.pd_spacing();
    let mut written = Vec::new();
    for &step in steps {
        let mut fields = Vec::new();
        for (k, dir) in runs.iter().enumerate() {
            let path = dir.join(format!("field_{step}.csv"));
            if path.exists() {
                fields.push((labels[k].clone(), read_csv(&path)?.1));
            }
        }
        let mut maps: Vec<FieldMap> = fields
            .iter()
            .map(|(label, rows)| FieldMap {
                title: format!("|u|, {label}"),
                points: rows.iter().map(|r| (r[0], r[1], r[2].hypot(r[3]))).collect(),
                own_scale: false,
            })
            .collect();
        if let [(l1, a), (l2, b)] = &fields[..] {
            if a.len() == b.len() {
                let diff = a.iter().zip(b).map(|(p, q)| (p[0], p[1], (p[2] - q[2]).hypot(p[3] - q[3]))).collect();
                maps.push(FieldMap { title: format!("|u({l1}) − u({l2})|"), points: diff, own_scale: true });
            }
        }
        let file = out.join(format!("field_{step}.png"));
        field_maps(&file, &format!("displacement |u| at t = {} ps", ps(step as f64 * dt)), &maps, cell, &frames)?;
        written.push(file);
    }
    Ok(written)
}

/// `peribridge overlay OUT RUN…`: the paper's Figs. 7–9 across runs of one scene —
/// `profiles_<step>.png` (u(x) of every run at each common profile step; for a baseline its
/// per-atom profile) and `residual.png` (log10 E_A/E(0) against t, the energy left in A).
pub fn overlay(out: &Path, runs: &[std::path::PathBuf], force: bool) -> Result<Vec<std::path::PathBuf>> {
    if runs.is_empty() {
        bail!(crate::error::InputError("overlay: name at least one run directory".into()));
    }
    if out.exists() && !out.is_dir() {
        bail!(crate::error::InputError(format!("--out {}: exists and is not a directory: choose another --out", out.display())));
    }
    if out.exists() && !force {
        bail!(crate::error::InputError(format!(
            "--out {} exists: choose another --out, or pass --force to write the figures into it",
            out.display()
        )));
    }
    // With --force a figure directory is rewritten in place (scripts/wave1d.sh redraws its
    // own); one this call made goes again if the overlay fails, so a refusal leaves nothing.
    let made = !out.exists();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let drawn = draw_overlays(out, runs);
    if drawn.is_err() && made {
        let _ = std::fs::remove_dir_all(out);
    }
    drawn
}

fn draw_overlays(out: &Path, runs: &[std::path::PathBuf]) -> Result<Vec<std::path::PathBuf>> {
    use crate::output::plot::{line_plot, Axes, Series};
    let summaries = runs.iter().map(|d| Summary::read(d)).collect::<Result<Vec<_>>>()?;
    let labels = run_labels(&summaries.iter().map(|s| (s.mode, &s.scene)).collect::<Vec<_>>());
    let scene = &summaries[0].scene;
    // One figure per step across runs of one lattice: a chain's profiles and a 2-D field do
    // not share axes.
    if let Some((dir, other)) = runs.iter().zip(&summaries).find(|(_, s)| s.scene.lattice.kind != scene.lattice.kind) {
        bail!(crate::error::InputError(format!(
            "overlay: {} is a {:?} scene and {} a {:?} one: overlay runs of one lattice",
            runs[0].display(),
            scene.lattice.kind.to_string(),
            dir.display(),
            other.scene.lattice.kind.to_string()
        )));
    }
    let steps = &scene.output.profiles;
    let mut written = Vec::new();
    let two_d = runs.iter().all(|d| d.join(format!("field_{}.csv", steps.first().copied().unwrap_or(0))).exists());
    if two_d {
        written.extend(field_overlays(out, runs, &labels, steps, scene)?);
    }
    let dt = scene.time.macro_step;
    for step in steps.iter().copied().filter(|_| !two_d) {
        let mut series = Vec::new();
        for (dir, label) in runs.iter().zip(&labels) {
            let path = dir.join(format!("profile_{step}.csv"));
            if path.exists() {
                series.push(Series::new(label.clone(), read_csv(&path)?.1.iter().map(|r| (r[0], r[1])).collect()));
            }
        }
        let file = out.join(format!("profiles_{step}.png"));
        let title = format!("displacement u(x) at t = {} ps", ps(step as f64 * dt));
        line_plot(&file, &Axes { title: &title, x: "x (Å)", y: "u (Å)", marks: &[] }, &series)?;
        written.push(file);
    }
    let mut series = Vec::new();
    for (dir, label) in runs.iter().zip(&labels) {
        let rows = read_csv(&dir.join("energy.csv"))?.1;
        let e0 = rows.first().map_or(1.0, |r| r[4]);
        series.push(Series::new(label.clone(), rows.iter().filter(|r| r[1] > 0.0).map(|r| (r[0], (r[1] / e0).log10())).collect()));
    }
    let file = out.join("residual.png");
    line_plot(&file, &Axes { title: "energy left in the atomistic region A", x: "t (ps)", y: "log10 E_A / E(0)", marks: &[] }, &series)?;
    written.push(file);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legends_name_the_method_and_tell_alike_runs_apart_by_scene() {
        let wave1d = Scene::load(Path::new("configs/wave1d.toml")).unwrap();
        let scene = |name: &str, filter: FilterKind| {
            let mut s = wave1d.clone();
            (s.name, s.filter.kind) = (name.to_string(), filter);
            s
        };
        let scenes = [
            scene("wave1d", FilterKind::Absorber),
            scene("wave1d-nofilter", FilterKind::None),
            scene("wave1d", FilterKind::Absorber),
            scene("wave1d-long", FilterKind::Absorber),
        ];
        let modes = [Mode::Baseline, Mode::Coupled, Mode::Coupled, Mode::Coupled];
        let labels = run_labels(&modes.into_iter().zip(&scenes).collect::<Vec<_>>());
        assert_eq!(labels, ["pure MD", "coupled: no filter", "coupled: absorber (wave1d)", "coupled: absorber (wave1d-long)"]);
    }
}
