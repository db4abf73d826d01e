//! `peribridge rk SCENE`: the spectral reflection sweep (docs/design.md section 4, wavepacket1d).
//! For each k h a narrow-band packet u = A e^{−(x−x₀)²/2s²} cos(k(x−x₀)) starts in A moving
//! toward T with the MD chain's group velocity v_g(k); the run stops when its rear has crossed
//! the T | M interface, which is also when the front of its reflection could first reach A's
//! free end. Then R = (E_A + E_T) / E(0) (reflected), T = E_M / E(0) (transmitted) and
//! L = absorbed / E(0) (taken out by the absorber). The same packet in the scene's pure-MD
//! baseline gives R_MD, the energy a dispersing packet leaves behind by itself; the table
//! reports both.

use anyhow::{bail, Context, Result};

use crate::initial::packet_frequency;
use crate::output::{Claim, RunDir, RunOptions};
use crate::scene::{FilterKind, InitialCondition, Region, Scene};

/// Packet amplitude (Å): strains of ~1e-5, so that the chain is linear. At wave1d's 0.01 Å the
/// Morse anharmonicity makes a second harmonic that grows with the distance travelled, and
/// R(kh = 0.9) measured 0.84 %, 2.3 % and 4.4 % after 500, 1075 and 1655 Å of travel; at 1e-4 Å
/// it is 0.370 % for both distances tried.
const AMPLITUDE: f64 = 1e-4;

/// One point of the sweep.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Point {
    /// A strip's interface angle to a lattice row (degrees; 2-D only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
    pub kh: f64,
    pub filter: FilterKind,
    pub reflected: f64,
    pub transmitted: f64,
    pub absorbed: f64,
    /// R of the same packet in pure MD (only with `baseline`).
    pub reflected_md: Option<f64>,
}

/// Along the packet's axis, the A | T boundary and the T | M interface (Å): half a site
/// beyond A's and T's last sites on the chain; in a strip half a row before T's first atom
/// and half a row beyond its last (the rhombi's jag and T's zig-zag outer edge in the strip
/// across the rows: the packet starts wholly in A, and the run stops once it is wholly past T).
fn boundaries(base: &Scene, geometry: &crate::scene::Geometry) -> (f64, f64) {
    let a0 = base.lattice.a0;
    if geometry.lattice.dim() == 1 {
        return ((geometry.atomistic_box.1[0] as f64 - 0.5) * a0, (geometry.inner_box.1[0] as f64 - 0.5) * a0);
    }
    let d = base.normal_axis();
    let half_row = if d == 0 { 0.5 * a0 } else { 0.25 * 3f64.sqrt() * a0 };
    let t = geometry.sites.iter().filter(|s| s.region == Region::Transition).map(|s| s.x[d]);
    let (lo, hi) = t.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
    (lo - half_row, hi + half_row)
}

/// The strip's normal axis at interface angle `angle` ([`Scene::normal_axis`]).
fn normal_axis(base: &Scene, angle: f64) -> usize {
    Scene { regions: crate::scene::RegionsSpec { interface_angle: Some(angle), ..base.regions.clone() }, ..base.clone() }.normal_axis()
}

/// A k h as a message shows it: plain in the ordinary range, scientific beyond.
fn shown(kh: f64) -> String {
    if (1e-3..1e4).contains(&kh) {
        format!("{kh}")
    } else {
        format!("{kh:.3e}")
    }
}

/// The least group velocity of a packet, as a fraction of the long waves': near the zone edge it
/// goes to 0 and the run's length without bound.
const MIN_GROUP_VELOCITY: f64 = 0.1;

/// The least σ k of a packet: below it the spectrum spans k itself (wave1d's default first
/// k h = 0.1 has σ k = 2.78).
const MIN_WIDTH_K: f64 = 2.5;

/// The scene of one packet: wavenumber k = kh / h, width min(6/k, 400 Å), centred 4 widths
/// (plus a margin) before the A | T boundary, run until its rear has crossed T. A strip's
/// `angle` (degrees) sets `regions.interface_angle`; its packet is plane and longitudinal,
/// along the strip's normal, with that direction's group velocity.
pub fn packet_scene(base: &Scene, kh: f64, filter: FilterKind, angle: Option<f64>) -> Result<Scene> {
    let mut s = base.clone();
    if angle.is_some() {
        s.regions.interface_angle = angle;
    }
    let geometry = s.geometry();
    let h = base.pd_spacing();
    let a0 = base.lattice.a0;
    let k = kh / h;
    if k * a0 >= std::f64::consts::PI {
        bail!("k h = {} is beyond the lattice's zone edge (k a0 = {:.3e} ≥ π)", shown(kh), k * a0);
    }
    let width = (6.0 / k).min(400.0);
    if width * k < MIN_WIDTH_K {
        bail!(
            "k h = {}: a packet of at most 400 Å holds {:.2e} wavelengths (σ k = {:.2e} < {MIN_WIDTH_K}): its spectrum is no longer one k; take k h ≥ {:.3}",
            shown(kh),
            width * k / std::f64::consts::TAU,
            width * k,
            MIN_WIDTH_K * h / 400.0
        );
    }
    let (x_a, x_int) = boundaries(&s, &geometry);
    let center = x_a - 4.0 * width - 100.0;
    if center - 4.0 * width < 0.0 {
        bail!("A ({x_a:.0} Å) is too short for a packet of width {width:.0} Å: it needs 8 widths and margins");
    }
    if base.material.analytic.is_none() {
        bail!("the sweep needs material.analytic");
    }
    let (_, vg) = packet_frequency(&s, k);
    let (_, long) = packet_frequency(&s, 1e-3 / a0);
    if vg < MIN_GROUP_VELOCITY * long {
        bail!(
            "k h = {}: its group velocity {vg:.3} Å/ps is {:.3} of the long waves' ({long:.3} Å/ps): the packet would take {:.0}× as long to cross T (at most {}× is run)",
            shown(kh),
            vg / long,
            long / vg,
            1.0 / MIN_GROUP_VELOCITY
        );
    }
    let duration_steps = ((x_int - center + 4.0 * width) / vg / base.time.macro_step).ceil();
    s.initial = InitialCondition::Wavepacket { amplitude: AMPLITUDE, width, center, wavenumber: k };
    s.time.duration = duration_steps * base.time.macro_step;
    s.output.profiles.clear();
    s.output.residual_times.clear();
    s.output.energy_interval = Some(5.0 * base.time.macro_step);
    s.filter.kind = filter;
    let at = angle.map_or(String::new(), |a| format!("-{a}deg"));
    s.name = format!("{}{at}-kh{kh:.2}-{filter:?}", base.name).to_lowercase();
    Ok(s)
}

/// Runs the sweep over `khs` for each filter kind (and, for a strip, each interface angle of
/// `angles`) and writes `rk.csv`, `rk.json` and `rk.png` into `out`. Angles 30° apart on the
/// same side of the 60° symmetry (0, 60, 120 or 30, 90, 150) give the same strip: each is
/// run once per k h and reported under every angle asked for.
pub fn sweep(
    base: &Scene,
    khs: &[f64],
    filters: &[FilterKind],
    angles: &[f64],
    baseline: bool,
    out: &std::path::Path,
    force: bool,
) -> Result<Vec<Point>> {
    // Every packet's scene built and validated before anything runs or is written: a k h the
    // scene cannot hold is bad input.
    for &kh in khs {
        for &filter in filters {
            for angle in angles.iter().map(|&a| Some(a)).chain(angles.is_empty().then_some(None)) {
                packet_scene(base, kh, filter, angle).and_then(|s| crate::run::validate(&s)).map_err(|e| {
                    crate::error::InputError(format!("--kh {}{}: {e:#}", shown(kh), angle.map_or(String::new(), |a| format!(" at {a}°"))))
                })?;
            }
        }
    }
    crate::interrupt::install();
    let claim = Claim::new(out, force).map_err(crate::error::InputError::from)?;
    let dir = RunDir::create(claim, "rk").map_err(crate::error::InputError::from)?;
    // The packets' runs go inside the sweep's own partial directory, so that a killed sweep
    // leaves them only there, where the next sweep of the target removes them.
    let scratch = dir.path("scratch");
    let quiet = RunOptions { out: None, force: true, progress: false, setup_only: false };
    let strip = !angles.is_empty();
    let cases: Vec<Option<f64>> = if strip { angles.iter().map(|&a| Some(a)).collect() } else { vec![None] };
    let mut points: Vec<Point> = Vec::new();
    for &kh in khs {
        for &angle in &cases {
            // The strip of an angle already run at this k h (the same normal axis), if any.
            let twin = angle.and_then(|a| {
                points.iter().filter(|p| p.kh == kh).filter_map(|p| p.angle_deg).find(|&b| normal_axis(base, b) == normal_axis(base, a))
            });
            if let Some(t) = twin {
                let same: Vec<Point> = points
                    .iter()
                    .filter(|p| p.kh == kh && p.angle_deg == Some(t))
                    .map(|p| Point { angle_deg: angle, ..p.clone() })
                    .collect();
                eprintln!("k h = {kh:.2} at {}°: the strip of {t}° (the lattice's 60° symmetry), not run again", angle.unwrap_or(0.0));
                points.extend(same);
                continue;
            }
            let at = angle.map_or(String::new(), |a| format!(" at {a}°"));
            let reflected_md = if baseline {
                let s = packet_scene(base, kh, FilterKind::None, angle)?;
                let md = crate::baseline::run(&s, &RunOptions { out: Some(scratch.join("md")), ..quiet.clone() });
                let o = md.map_err(|e| crate::interrupt::restate(e, &format!("at k h = {kh}{at}")))?;
                o.summary()?.metrics.residual_energy
            } else {
                None
            };
            for &filter in filters {
                let s = packet_scene(base, kh, filter, angle)?;
                let run = crate::run::run(&s, &RunOptions { out: Some(scratch.join("run")), ..quiet.clone() });
                let o = run.map_err(|e| crate::interrupt::restate(e, &format!("at k h = {kh}{at}")))?;
                let m = &o.summary()?.metrics;
                let [in_a, in_t, in_m] = m.final_energy_fractions.unwrap_or([f64::NAN; 3]);
                let p = Point {
                    angle_deg: angle,
                    kh,
                    filter,
                    // At the stop the incident packet has left A ∪ T, so all of A ∪ T's energy is
                    // reflected.
                    reflected: in_a + in_t,
                    transmitted: in_m,
                    absorbed: m.absorbed_energy.unwrap_or(f64::NAN),
                    reflected_md,
                };
                let md = p.reflected_md.map_or(String::new(), |r| format!(" (pure MD {r:.3e})"));
                eprintln!("k h = {kh:.2}{at} {filter}: R = {:.3e}{md}, T = {:.4}, absorbed {:.3e}", p.reflected, p.transmitted, p.absorbed);
                points.push(p);
            }
        }
    }
    let code = |f: FilterKind| match f {
        FilterKind::None => 0.0,
        FilterKind::Frozen => 1.0,
        FilterKind::Absorber => 2.0,
    };
    let mut columns = vec![
        "kh",
        "filter_0none_1frozen_2absorber",
        "reflected_fraction",
        "transmitted_fraction",
        "absorbed_fraction",
        "reflected_fraction_md",
    ];
    if strip {
        columns.insert(0, "angle_deg");
    }
    dir.write_csv(
        "rk.csv",
        &columns,
        points.iter().map(|p| {
            let row = [p.kh, code(p.filter), p.reflected, p.transmitted, p.absorbed, p.reflected_md.unwrap_or(f64::NAN)];
            p.angle_deg.into_iter().chain(row).collect()
        }),
    )?;
    dir.write_json("rk.json", &points)?;
    let log_r = |r: f64| r.max(1e-9).log10();
    let mut series: Vec<crate::output::plot::Series> = Vec::new();
    // One set of curves per strip run: the angles of one strip share them.
    let mut drawn: Vec<usize> = Vec::new();
    for &angle in &cases {
        let at = match angle {
            None => String::new(),
            Some(a) if drawn.contains(&normal_axis(base, a)) => continue,
            Some(a) => {
                drawn.push(normal_axis(base, a));
                let same: Vec<String> =
                    angles.iter().filter(|&&b| normal_axis(base, b) == normal_axis(base, a)).map(|b| format!("{b}°")).collect();
                format!(", {} to a row", same.join(" = "))
            }
        };
        let of = |p: &&Point| p.angle_deg == angle;
        for &f in filters {
            series.push(crate::output::plot::Series::new(
                format!("R, filter {f}{at}"),
                points.iter().filter(of).filter(|p| p.filter == f).map(|p| (p.kh, log_r(p.reflected))).collect(),
            ));
        }
        if baseline {
            series.push(crate::output::plot::Series::new(
                format!("R of pure MD (packet's own tail){at}"),
                points
                    .iter()
                    .filter(of)
                    .filter(|p| p.filter == filters[0])
                    .map(|p| (p.kh, log_r(p.reflected_md.unwrap_or(1e-9))))
                    .collect(),
            ));
        }
    }
    let what = if strip { "R(k, θ), θ the interface's angle to a lattice row" } else { "R(k)" };
    crate::output::plot::line_plot(
        &dir.path("rk.png"),
        &crate::output::plot::Axes { title: &format!("{}: reflection coefficient {what}", base.name), x: "k h", y: "log10 R", marks: &[] },
        &series,
    )?;
    if scratch.exists() {
        std::fs::remove_dir_all(&scratch).with_context(|| format!("removing {}", scratch.display()))?;
    }
    dir.finish()?;
    Ok(points)
}
