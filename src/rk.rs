//! `peribridge rk SCENE`: the spectral reflection sweep (DESIGN.md section 4, wavepacket1d).
//! For each k h a narrow-band packet u = A e^{−(x−x₀)²/2s²} cos(k(x−x₀)) starts in A moving
//! toward T with the MD chain's group velocity v_g(k); the run stops when its rear has crossed
//! the T | M interface, which is also when the front of its reflection could first reach A's
//! free end. Then R = (E_A + E_T) / E(0) (reflected), T = E_M / E(0) (transmitted) and
//! L = absorbed / E(0) (taken out by the absorber). The same packet in the scene's pure-MD
//! baseline gives R_MD, the energy a dispersing packet leaves behind by itself; the table
//! reports both.

use anyhow::{bail, Context, Result};

use crate::initial::chain_omega;
use crate::output::{Claim, RunDir, RunOptions};
use crate::scene::{FilterKind, InitialCondition, Scene};

/// Packet amplitude (Å): strains of ~1e-5, so that the chain is linear. At wave1d's 0.01 Å the
/// Morse anharmonicity makes a second harmonic that grows with the distance travelled, and
/// R(kh = 0.9) measured 0.84 %, 2.3 % and 4.4 % after 500, 1075 and 1655 Å of travel; at 1e-4 Å
/// it is 0.370 % for both distances tried.
const AMPLITUDE: f64 = 1e-4;

/// One point of the sweep.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Point {
    pub kh: f64,
    pub filter: FilterKind,
    pub reflected: f64,
    pub transmitted: f64,
    pub absorbed: f64,
    /// R of the same packet in pure MD (only with `baseline`).
    pub reflected_md: Option<f64>,
}

/// The scene of one packet: wavenumber k = kh / h, width min(6/k, 400 Å), centred 4 widths
/// (plus a margin) before the A | T boundary, run until its rear has crossed T.
pub fn packet_scene(base: &Scene, kh: f64, filter: FilterKind) -> Result<Scene> {
    let geometry = base.geometry();
    let h = crate::peridynamics::grid::spacing(base);
    let a0 = base.lattice.a0;
    let k = kh / h;
    if k * a0 >= std::f64::consts::PI {
        bail!("k h = {kh} is beyond the chain's zone edge (k a0 = {:.3} ≥ π)", k * a0);
    }
    let width = (6.0 / k).min(400.0);
    let x_int = (geometry.inner_box.1[0] as f64 - 0.5) * a0;
    let x_a = (geometry.atomistic_box.1[0] as f64 - 0.5) * a0;
    let center = x_a - 4.0 * width - 100.0;
    if center - 4.0 * width < 0.0 {
        bail!("A ({x_a:.0} Å) is too short for a packet of width {width:.0} Å: it needs 8 widths and margins");
    }
    let pot = base.material.analytic.ok_or_else(|| anyhow::anyhow!("the sweep needs material.analytic"))?.build();
    let (m, dk) = (base.mass(), 1e-6 * k);
    let vg = (chain_omega(pot.as_ref(), a0, m, k + dk) - chain_omega(pot.as_ref(), a0, m, k - dk)) / (2.0 * dk);
    let duration_steps = ((x_int - center + 4.0 * width) / vg / base.time.macro_step).ceil();
    let mut s = base.clone();
    s.initial = InitialCondition::Wavepacket { amplitude: AMPLITUDE, width, center, wavenumber: k };
    s.time.duration = duration_steps * base.time.macro_step;
    s.output.profiles.clear();
    s.output.residual_times.clear();
    s.output.energy_interval = Some(5.0 * base.time.macro_step);
    s.filter.kind = filter;
    s.name = format!("{}-kh{kh:.2}-{filter:?}", base.name).to_lowercase();
    Ok(s)
}

/// Runs the sweep over `khs` for each filter kind and writes `rk.csv`, `rk.json` and `rk.png`
/// into `out`.
pub fn sweep(base: &Scene, khs: &[f64], filters: &[FilterKind], baseline: bool, out: &std::path::Path, force: bool) -> Result<Vec<Point>> {
    crate::interrupt::install();
    let claim = Claim::new(out, force).map_err(crate::error::InputError::from)?;
    let dir = RunDir::create(claim, "rk").map_err(crate::error::InputError::from)?;
    // The packets' runs go inside the sweep's own partial directory, so that a killed sweep
    // leaves them only there, where the next sweep of the target removes them.
    let scratch = dir.path("scratch");
    let quiet = RunOptions { out: None, force: true, progress: false };
    let mut points = Vec::new();
    for &kh in khs {
        let reflected_md = if baseline {
            let s = packet_scene(base, kh, FilterKind::None)?;
            let md = crate::baseline::run(&s, &RunOptions { out: Some(scratch.join("md")), ..quiet.clone() });
            let o = md.map_err(|e| crate::interrupt::restate(e, &format!("at k h = {kh}")))?;
            o.summary["metrics"]["residual_energy"].as_f64()
        } else {
            None
        };
        for &filter in filters {
            let s = packet_scene(base, kh, filter)?;
            let run = crate::run::run(&s, &RunOptions { out: Some(scratch.join("run")), ..quiet.clone() });
            let o = run.map_err(|e| crate::interrupt::restate(e, &format!("at k h = {kh}")))?;
            let m = &o.summary["metrics"];
            let f = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
            let p = Point {
                kh,
                filter,
                // At the stop the incident packet has left A ∪ T, so all of A ∪ T's energy is
                // reflected.
                reflected: m["final_energy_fractions"][0].as_f64().unwrap_or(f64::NAN)
                    + m["final_energy_fractions"][1].as_f64().unwrap_or(f64::NAN),
                transmitted: m["final_energy_fractions"][2].as_f64().unwrap_or(f64::NAN),
                absorbed: f("absorbed_energy"),
                reflected_md,
            };
            let md = p.reflected_md.map_or(String::new(), |r| format!(" (pure MD {r:.3e})"));
            eprintln!("k h = {kh:.2} {filter:?}: R = {:.3e}{md}, T = {:.4}, absorbed {:.3e}", p.reflected, p.transmitted, p.absorbed);
            points.push(p);
        }
    }
    let code = |f: FilterKind| match f {
        FilterKind::None => 0.0,
        FilterKind::Frozen => 1.0,
        FilterKind::Absorber => 2.0,
    };
    dir.write_csv(
        "rk.csv",
        &[
            "kh",
            "filter_0none_1frozen_2absorber",
            "reflected_fraction",
            "transmitted_fraction",
            "absorbed_fraction",
            "reflected_fraction_md",
        ],
        points.iter().map(|p| vec![p.kh, code(p.filter), p.reflected, p.transmitted, p.absorbed, p.reflected_md.unwrap_or(f64::NAN)]),
    )?;
    dir.write_json("rk.json", &points)?;
    let mut series: Vec<crate::output::plot::Series> = filters
        .iter()
        .map(|&f| {
            crate::output::plot::Series::new(
                format!("R, filter {f:?}"),
                points.iter().filter(|p| p.filter == f).map(|p| (p.kh, p.reflected.max(1e-9).log10())).collect(),
            )
        })
        .collect();
    if baseline {
        series.push(crate::output::plot::Series::new(
            "R of pure MD (packet's own tail)",
            points.iter().filter(|p| p.filter == filters[0]).map(|p| (p.kh, p.reflected_md.unwrap_or(1e-9).max(1e-9).log10())).collect(),
        ));
    }
    crate::output::plot::line_plot(
        &dir.path("rk.png"),
        &crate::output::plot::Axes { title: &format!("{}: reflection coefficient R(k)", base.name), x: "k h", y: "log10 R", marks: &[] },
        &series,
    )?;
    if scratch.exists() {
        std::fs::remove_dir_all(&scratch).with_context(|| format!("removing {}", scratch.display()))?;
    }
    dir.finish()?;
    Ok(points)
}
