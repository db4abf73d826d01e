//! The periodic strip of issue 12's R(k, θ) (`configs/strip2d.toml`, docs/coupling.md
//! "R(k, θ)") through LAMMPS: the patch test across the periodic wrap, energy conservation of a
//! plane packet without absorber, the reflection of a wave M carries at both interface
//! directions, and the flags `peribridge rk` refuses.

use std::path::PathBuf;
use std::process::Command;

use peribridge::coupling::seam::macro_mesh;
use peribridge::output::RunOptions;
use peribridge::run::coupled::Coupled;
use peribridge::scene::{FilterKind, Scene};

/// `configs/strip2d.toml` at interface angle `angle`, with A `a` atoms and M `m` points along
/// the normal.
fn strip(angle: f64, a: usize, m: usize) -> Scene {
    let text = std::fs::read_to_string("configs/strip2d.toml").unwrap();
    let mut s = Scene::parse(&text).unwrap();
    s.regions.interface_angle = Some(angle);
    s.regions.atomistic[0] = a;
    s.regions.macro_points[0] = m;
    s
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("peribridge-rk2d-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_peribridge"))
}

/// Under a uniform H that is periodic along the strip (u a function of the normal coordinate
/// only: H_xx, H_yx across the rows; H_yy, H_xy along a row) every atom (LAMMPS's force plus
/// the join's) and every M point has no force, to 1e-10 of φ''(a0) a0 |H|, as the rectangle's
/// patch test (tests/coupled2d.rs), but for the strip's two free ends: A's first 4 a0 (the
/// lattice's free surface carries the traction P n) and M's far ring. Atoms and points at the
/// box's periodic edges see their neighbours through the wrap (LAMMPS's images, the seam's and
/// the mesh's nearest images); a missing or wrong image there leaves a force of the bond
/// scale (the rectangle's full-weight test: 0.37–0.57).
#[test]
fn patch_test_across_the_periodic_wrap() {
    let mut report = Vec::new();
    for angle in [0.0, 90.0] {
        let s = strip(angle, 36, 8);
        let g = s.geometry();
        let period = s.period().unwrap();
        let d = s.normal_axis();
        let (md, ma) = (0.0965, 2.71);
        let bound = 1e-10 * 2.0 * md * ma * ma * s.lattice.a0 * 1e-3;
        let start = g.sites.iter().map(|x| x.x[d]).fold(f64::INFINITY, f64::min);
        for component in [d, period.axis] {
            let u0: Vec<[f64; 3]> = g
                .sites
                .iter()
                .map(|x| {
                    let mut u = [0.0; 3];
                    u[component] = 1e-3 * x.x[d];
                    u
                })
                .collect();
            let v0 = vec![[0.0; 3]; u0.len()];
            let mut c = Coupled::new(&s, g.clone(), &u0, &v0, false).unwrap();
            c.lammps(|l| l.command("run 0 post no")).unwrap().unwrap();
            let f = c.lmp.gather("f", 3).unwrap();
            let (mut atoms, mut edge) = (0.0f64, 0.0f64);
            for (k, &i) in c.lmp_sites.iter().enumerate() {
                let x = g.sites[i].x;
                if x[d] < start + 4.0 * s.lattice.a0 {
                    continue;
                }
                let n = f[3 * k].hypot(f[3 * k + 1]);
                atoms = atoms.max(n);
                // Within a cutoff of the box's periodic edges.
                if x[period.axis] - period.lo < 4.4 || period.lo + period.length - x[period.axis] < 4.4 {
                    edge = edge.max(n);
                }
            }
            let side = &c.side;
            let join: Vec<usize> = side.join_points().to_vec();
            let outer = macro_mesh(side.body.x(), 3.0 * s.lattice.a0, period.lengths()).unwrap().boundary_nodes(side.body.len());
            let mut points = 0.0f64;
            for (p, &rim) in outer.iter().enumerate() {
                if rim && !join.contains(&p) {
                    continue;
                }
                let (fb, fi) = (side.body.force()[p], side.interface_force(p));
                points = points.max((fb[0] + fi[0]).hypot(fb[1] + fi[1]));
            }
            report.push(format!(
                "{angle}°, u_{component} = 1e-3 X_{d}: atoms {:.2e} (at the periodic edges {:.2e}), points {:.2e} of the bond scale",
                atoms / (bound * 1e10),
                edge / (bound * 1e10),
                points / (bound * 1e10)
            ));
            assert!(edge > 0.0 && atoms <= bound && points <= bound, "{}", report.last().unwrap());
        }
    }
    eprintln!("{}", report.join("\n"));
}

fn energy_rows(dir: &std::path::Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
    text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

fn drift(rows: &[Vec<f64>]) -> f64 {
    let e0 = rows[0][4];
    rows.iter().map(|r| ((r[4] - e0) / e0).abs()).fold(0.0, f64::max)
}

/// Without absorber the coupled strip is Hamiltonian (docs/join2d.md section 4), so a kh = 0.9
/// plane packet across the rows (the interface with the jag and T's zig-zag edge) keeps its
/// energy to the integrators' own errors: with M stepped every MD step the coupled run's
/// largest |E(t) − E(0)|/E(0) is within 2× pure MD's on the same strip (velocity Verlet of the
/// same waves); at Δt_m = 8 Δt_a r-RESPA adds M's own Verlet error, within (ω Δt_m)²/4 of the
/// energy M holds (≤ E0) at the packet's carrier ω (docs/join2d.md section 4's bound per mode).
#[test]
fn a_plane_packet_conserves_the_energy_without_absorber() {
    let base = strip(90.0, 198, 32);
    let s = peribridge::rk::packet_scene(&base, 0.9, FilterKind::None, None).unwrap();
    let k = 0.9 / (3.0 * s.lattice.a0);
    let (omega, _) = peribridge::initial::packet_frequency(&s, k);
    let mut every_step = s.clone();
    every_step.time.macro_step = every_step.time.md_step;
    let opts = |name: &str| RunOptions { out: Some(tmp(name)), force: true, progress: false, setup_only: false };
    let run = peribridge::run::run(&s, &opts("energy-run")).unwrap();
    let run1 = peribridge::run::run(&every_step, &opts("energy-run1")).unwrap();
    let md = peribridge::baseline::run(&s, &opts("energy-md")).unwrap();
    let (dc, d1, db) = (drift(&energy_rows(&run.dir)), drift(&energy_rows(&run1.dir)), drift(&energy_rows(&md.dir)));
    let verlet = (omega * s.time.macro_step).powi(2) / 4.0;
    eprintln!(
        "max |E(t) - E(0)|/E(0) over {} ps: pure MD {db:.3e}; coupled, M every MD step {d1:.3e} ({:.2}×), at Δt_m = 8 Δt_a {dc:.3e} (M's Verlet bound {verlet:.2e})",
        s.time.duration,
        d1 / db
    );
    assert!(d1 <= 2.0 * db, "M every MD step: {d1:e} against pure MD {db:e}");
    assert!(dc <= verlet, "Δt_m = 8 Δt_a: {dc:e} against M's Verlet bound {verlet:e}");
}

/// At kh = 0.6, which the mesh carries with a phase error below 1 % (docs/join2d.md section 12),
/// the coupled strip with the absorber reflects less than 5e-4 of the packet at both interface
/// directions (measured on configs/strip2d.toml: see docs/coupling.md "R(k, θ)"; the join
/// alone, without LAMMPS, cells or absorber, at kh = 0.5: 1.5e-4, docs/join2d.md section 10;
/// the 1-D chain 2.9e-4), far above the packet's
/// own tail in pure MD (R_MD ~ 1e-9: the bound tests the join, not the packet); 30° is run as
/// 90°'s strip and reported with its figures; the energy balance R + T + absorbed closes to
/// 1e-3. The absorber takes at most 1e-3 of this wave, which M carries, and never a negative
/// amount: it is passive (`mmmd::Absorber2`; session 8's fit took 1.1 % of such waves at 0°
/// and returned 0.7 % at 30°).
#[test]
fn the_strip_reflects_little_of_a_wave_m_carries() {
    // The shortest A and M that hold the kh = 0.6 packet (86 Å wide) at both angles.
    let base = strip(90.0, 318, 48);
    let out = tmp("sweep");
    let points = peribridge::rk::sweep(&base, &[0.6], &[FilterKind::Absorber], &[0.0, 30.0, 90.0], true, &out, false).unwrap();
    assert_eq!(points.len(), 3);
    for p in &points {
        let md = p.reflected_md.unwrap();
        assert!(p.reflected < 5e-4 && md < 1e-2 * p.reflected, "{p:?}");
        assert!((p.reflected + p.transmitted + p.absorbed - 1.0).abs() < 1e-3, "{p:?}");
        assert!((0.0..1e-3).contains(&p.absorbed), "{p:?}");
    }
    assert_eq!(points[1].reflected, points[2].reflected);
    assert_ne!(points[0].reflected, points[2].reflected);
    let csv = std::fs::read_to_string(out.join("rk.csv")).unwrap();
    assert!(csv.starts_with("angle_deg,kh,"), "{csv}");
    assert_eq!(csv.lines().count(), 4);
}

/// The flags and keys of a strip sweep that are refused, with exit 2 and the flag or field.
#[test]
fn rk_refuses_bad_angles_and_strips() {
    let out = tmp("refused");
    let cases = [
        (vec!["configs/strip2d.toml", "--angles", "45"], "--angles"),
        (vec!["configs/strip2d.toml", "--angles", "0,x"], "--angles"),
        (vec!["configs/wavepacket1d.toml", "--angles", "0"], "--angles"),
    ];
    for (args, field) in cases {
        let o = bin().arg("rk").args(&args).args(["--out", out.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(field), "{args:?}: {err}");
        assert!(!out.exists());
    }
    let text = std::fs::read_to_string("configs/strip2d.toml").unwrap();
    for (old, new, field) in [
        ("atomistic = [600, 18]", "atomistic = [600, 12]", "regions.atomistic"),
        ("macro_points = [110, 6]", "macro_points = [110, 5]", "regions.macro_points"),
        ("interface_angle = 90.0", "interface_angle = 45.0", "regions.interface_angle"),
        ("layout = \"strip\"", "layout = \"rectangle\"", "regions.interface_angle"),
    ] {
        assert!(text.contains(old), "{old}");
        let e = Scene::parse(&text.replacen(old, new, 1)).unwrap_err().to_string();
        assert!(e.contains(field), "{new}: {e}");
    }
}
