//! The coupled run's pieces against pure LAMMPS MD of the same chain.

use std::path::Path;

use peribridge::coupling::{self, TransitionZone};
use peribridge::initial::initial_state;
use peribridge::lammps::Tag;
use peribridge::scene::Scene;

fn wave1d() -> Scene {
    Scene::load(Path::new("configs/wave1d.toml")).unwrap()
}

/// Displacements of the whole wave1d chain at each of `stops` (MD steps), with the sites in
/// `block` (5-atom cells) moved by peribridge as MMMD supercells, or none.
fn chain_run(block: Option<std::ops::Range<usize>>, atomwise: bool, stops: &[u64]) -> Vec<Vec<f64>> {
    let s = wave1d();
    let g = s.geometry();
    let sites: Vec<[f64; 3]> = g.sites.iter().map(|s| s.x).collect();
    let mut lmp = peribridge::md::open_scene(&s, &sites, 1).unwrap();
    let (u0, v0) = initial_state(&s, &g);
    let n = sites.len();
    let ids: Vec<Tag> = (1..=n as Tag).collect();
    let x0: Vec<[f64; 3]> = sites.iter().zip(&u0).map(|(x, u)| [x[0] + u[0], 0.0, 0.0]).collect();
    lmp.scatter_subset("x", 3, &ids, &x0.concat()).unwrap();
    lmp.scatter_subset("v", 3, &ids, &v0.concat()).unwrap();
    let zone = match &block {
        None => {
            lmp.command("fix integrate all nve").unwrap();
            None
        }
        Some(r) => {
            let cells = r
                .clone()
                .step_by(5)
                .map(|c| {
                    let idx: Vec<usize> = (c..c + 5).collect();
                    (
                        idx.iter().map(|&i| i as Tag + 1).collect(),
                        idx.iter().map(|&i| sites[i]).collect(),
                        vec![s.material.mass; 5],
                        idx.iter().map(|&i| x0[i]).collect(),
                        idx.iter().map(|&i| v0[i]).collect(),
                    )
                })
                .collect();
            let mut zone = TransitionZone::new(1, cells, s.time.md_step);
            zone.atomwise = atomwise;
            let a: Vec<Tag> = (0..n).filter(|i| !r.contains(i)).map(|i| i as Tag + 1).collect();
            Some(coupling::attach(&mut lmp, zone, &a).unwrap())
        }
    };
    lmp.command("run 0 post no").unwrap();
    let mut out = Vec::new();
    let mut step = 0;
    for &stop in stops {
        lmp.command(&format!("run {} pre no post no", stop - step)).unwrap();
        step = stop;
        let x = lmp.gather("x", 3).unwrap();
        let mut u: Vec<f64> = (0..n).map(|i| x[3 * i] - sites[i][0]).collect();
        if let (Some(z), Some(r)) = (&zone, &block) {
            let z = z.borrow();
            for (c, xs) in z.x_now.iter().enumerate() {
                for (k, x) in xs.iter().enumerate() {
                    let i = r.start + 5 * c + k;
                    u[i] = x[0] - sites[i][0];
                }
            }
        }
        out.push(u);
    }
    out
}

#[test]
fn a_free_mmmd_block_moves_as_the_atoms_would() {
    // Ten cells (atoms 600–649, x ≈ 1727–1868 Å) inside the wave1d chain; the pulse (x ≤ 800 Å
    // at t = 0, 65 Å/ps) runs through them between ~14 and ~30 ps. One time step for all.
    // Both integrations of the cells: their own variables r, φ, S (velocity Verlet in them,
    // differing from Cartesian Verlet by O(Δt³ φ̇ S̈) per step) and atom by atom (the
    // coupled run's default for free single-rate cells).
    let stops = [10_000, 20_000, 30_000];
    let md = chain_run(None, true, &stops);
    for atomwise in [false, true] {
        let mmmd = chain_run(Some(600..650), atomwise, &stops);
        for (k, (a, b)) in md.iter().zip(&mmmd).enumerate() {
            let umax = a.iter().fold(0.0f64, |m, u| m.max(u.abs()));
            let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            eprintln!("atom by atom {atomwise}, t = {} ps: max |u − u_MD| / max |u| = {:.3e}", stops[k] / 1000, err / umax);
            assert!(err <= 1e-6 * umax, "t = {} ps: {err:e} vs max |u| {umax:e}", stops[k] / 1000);
        }
    }
}

#[test]
fn uniform_strain_puts_no_force_on_any_atom_cell_or_point() {
    // u = ε X over the whole coupled wave1d chain (A, the 40-cell T with its absorber, M).
    // Exempt: the two free ends, which carry the applied traction — the first atom, and the
    // last two PD points (the correspondence model's surface: 1.5 P and −0.5 P).
    let s = wave1d();
    let g = s.geometry();
    // ε = 1 %: positions of up to 3600 Å carry 1e-13 Å of round-off, i.e. ~3e-13 eV/Å of force;
    // 1e-10 of the tension at this strain (4e-12 eV/Å) is above that floor.
    let eps = 1e-2;
    let u0: Vec<[f64; 3]> = g.sites.iter().map(|s| [eps * s.x[0], 0.0, 0.0]).collect();
    let v0 = vec![[0.0; 3]; u0.len()];
    let mut c = peribridge::run::coupled::Coupled::new(&s, &u0, &v0, false).unwrap();
    c.lmp.command("run 0 post no").unwrap();
    // The scale: the bond tension φ'(a0 (1 + ε)) ≈ φ''(a0) a0 ε.
    let scale = 2.0 * 0.0965 * 2.71 * 2.71 * 2.878 * eps;
    let tol = 1e-10 * scale;
    let f = c.lmp.gather("f", 3).unwrap();
    let mut worst: Vec<(&str, usize, f64)> = Vec::new();
    let mut check = |what: &'static str, i: usize, v: f64| match worst.iter_mut().find(|w| w.0 == what) {
        Some(w) if v.abs() > w.2.abs() => *w = (what, i, v),
        Some(_) => {}
        None => worst.push((what, i, v)),
    };
    for (k, &i) in c.lmp_sites.iter().enumerate() {
        if g.sites[i].region == peribridge::scene::Region::Atomistic && k > 0 {
            check("A atom", k, f[3 * k]);
        }
    }
    let z = c.zone.borrow();
    for (cell, fs) in z.f_now.iter().enumerate() {
        for (a, fa) in fs.iter().enumerate() {
            check("T atom (with the interface bond)", 5 * cell + a, fa[0]);
        }
        // The cell's generalised forces: M r̈ and φ̈ J (in eV/Å and eV).
        let acc = z.cells[cell].accelerations(fs);
        check("cell M r̈", cell, acc.r[0] * z.cells[cell].total_mass / 9648.533);
        check("cell φ̈ J / |S|", cell, acc.phi[0][0] * z.cells[cell].j0[0][0] / 9648.533 / 5.756);
    }
    let side = c.side.borrow();
    let n = side.body.len();
    for a in 0..n - 2 {
        let mut fa = side.body.force[a][0];
        for (j, b) in side.bonds.iter().enumerate() {
            if b.point == a {
                fa += side.interface_force(j)[0];
            }
        }
        check("PD point", a, fa);
    }
    for (what, i, v) in &worst {
        eprintln!("largest under uniform strain: {what} {i}: {v:.3e} (bond tension {scale:.3e} eV/Å)");
        assert!(v.abs() <= tol, "{what} {i}: {v:e} > {tol:e}");
    }
}

/// wave1d-nofilter for `duration` ps with the macro step `macro_step` (0.006: the paper's
/// schedule, with Δt_r = Δt_φ = 2 fs for the transition cells; otherwise that step for all),
/// sampled every 0.3 ps.
fn long_run(macro_step: &str, duration: &str) -> serde_json::Value {
    let text = std::fs::read_to_string("configs/wave1d-nofilter.toml").unwrap();
    let one_step = "transition = { r = 0.001, phi = 0.001, s = 0.001 }";
    assert!(text.contains(one_step));
    let transition = if macro_step == "0.006" {
        "transition = { r = 0.002, phi = 0.002, s = 0.001 }".to_string()
    } else {
        format!("transition = {{ r = {macro_step}, phi = {macro_step}, s = {macro_step} }}")
    };
    let text = text.replace(one_step, &transition);
    let text = text
        .replace("macro_step = 0.006", &format!("macro_step = {macro_step}"))
        .replace("duration = 50.0", &format!("duration = {duration}"))
        .replace("energy_interval = 0.03", "energy_interval = 0.3")
        .replace("profiles = [2250, 5000]", "profiles = []")
        .replace("residual_times = [30.0, 50.0]", "residual_times = []");
    let s = Scene::parse(&text).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let opts = peribridge::output::RunOptions { out: Some(tmp.path().join("run")), force: false, progress: false };
    peribridge::run::run(&s, &opts).unwrap().summary
}

#[test]
fn without_absorber_energy_and_momentum_are_conserved_over_300_ps() {
    // The pulse crosses the T | M interface, reflects at the free right end and crosses back,
    // several times. Velocity Verlet's own fluctuation is (ωΔt)²/8: ≈ 2e-6 at 1 fs and ≈ 7e-5
    // for the PD at 6 fs at kh = 0.9 (docs/peridynamics.md) — the bounds are 1e-5 and 1e-4.
    // "0.006" is the paper's schedule: Δt_m = 6 fs, Δt_r = Δt_φ = 2 fs, Δt_s = Δt_a = 1 fs.
    // Momentum: with one step for all it is conserved to round-off. With the paper's schedule
    // A's atoms take the T atoms' forces every step while r takes them every other step (2 Δt
    // at once), so Σ m v is off by the alternating sum Σ (−1)^n Δt f^n: bounded, O(Δt f), not
    // growing — 1e-5 of Σ m |v|.
    for (dt_m, bound, p_bound) in [("0.001", 1e-5, 1e-10), ("0.006", 1e-4, 1e-5)] {
        let summary = long_run(dt_m, "300.0");
        let m = &summary["metrics"];
        let drift = m["energy_drift"].as_f64().unwrap();
        let p = m["momentum_relative"].as_f64().unwrap();
        eprintln!("Δt_m = {dt_m} ps: energy drift over 300 ps {drift:.3e}, |Σ m v| / Σ m |v| = {p:.1e}");
        assert!(drift <= bound, "Δt_m = {dt_m}: drift {drift:e} > {bound:e}");
        assert!(p <= p_bound, "momentum {p:e}");
    }
}

#[test]
fn wave1d_leaves_no_more_in_a_than_pure_md_and_matches_it_in_m() {
    // The bounds: ε_res(30 ps) − ε_res,MD(30 ps) ≤ 1e-3 and e_M(5000 Δt_m) ≤ 2 %.
    // At 50 ps, when the pulse has left A in pure MD (4.6e-6), the coupled run keeps the
    // reflection of the T | M junction: ≈ 1.5e-3, bounded here at 2e-3 (docs/coupling.md).
    let tmp = tempfile::tempdir().unwrap();
    let s = wave1d();
    let opts = |d: &str| peribridge::output::RunOptions { out: Some(tmp.path().join(d)), force: false, progress: false };
    let coupled = peribridge::run::run(&s, &opts("coupled")).unwrap();
    let base = peribridge::baseline::run(&s, &opts("baseline")).unwrap();
    let res = |o: &serde_json::Value, t: &str| o["metrics"]["residual_energy_at"][t].as_f64().unwrap();
    let (c30, b30, c50, b50) =
        (res(&coupled.summary, "30"), res(&base.summary, "30"), res(&coupled.summary, "50"), res(&base.summary, "50"));
    let errors = peribridge::compare::compare(&coupled.dir, &base.dir).unwrap();
    let e5000 = errors.iter().find(|e| e.0 == 5000).unwrap().1;
    eprintln!("ε_res 30 ps: {c30:.3e} (MD {b30:.3e}); 50 ps: {c50:.3e} (MD {b50:.3e}); e_M(5000) = {e5000:.3e}");
    assert!(c30 - b30 <= 1e-3, "ε_res(30) excess {}", c30 - b30);
    assert!(c50 - b50 <= 2e-3, "ε_res(50) excess {}", c50 - b50);
    assert!(e5000 <= 0.02, "macro error {e5000}");
}

#[test]
fn the_absorber_passes_what_pd_carries_and_takes_what_it_cannot() {
    // Linear packets (1e-4 Å). PD's top frequency 2c/h is the MD chain's at kh ≈ 2.0.
    let base = Scene::load(Path::new("configs/wavepacket1d.toml")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let points =
        peribridge::rk::sweep(&base, &[0.6, 0.9, 2.4], &[peribridge::scene::FilterKind::Absorber], false, &tmp.path().join("rk"), false)
            .unwrap();
    for p in &points {
        eprintln!("k h = {}: R = {:.3e}, T = {:.4}, absorbed {:.3e}", p.kh, p.reflected, p.transmitted, p.absorbed);
        if p.kh <= 0.9 {
            assert!(p.reflected <= 0.01, "R({}) = {}", p.kh, p.reflected);
            assert!(p.absorbed <= 0.005, "absorbed {} at kh = {}", p.absorbed, p.kh);
        } else {
            assert!(p.absorbed >= 0.9, "absorbed {} at kh = {}", p.absorbed, p.kh);
        }
    }
    assert!(tmp.path().join("rk/rk.png").is_file() && tmp.path().join("rk/rk.csv").is_file());
}

#[test]
fn a_macro_step_past_the_stable_limit_is_refused_and_with_force_stopped_before_nan() {
    // wave1d's PD body is stable below 0.2194 ps; 0.329 ps is 1.5 × that.
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("configs/wave1d.toml")
        .unwrap()
        .replace("macro_step = 0.006", "macro_step = 0.329")
        .replace("duration = 50.0", "duration = 32.9")
        .replace("energy_interval = 0.03", "energy_interval = 0.329")
        .replace("profiles = [2250, 5000]", "profiles = []")
        .replace("residual_times = [30.0, 50.0]", "residual_times = []");
    let scene = tmp.path().join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let out = tmp.path().join("run");
    let bin = env!("CARGO_BIN_EXE_peribridge");
    let refused = std::process::Command::new(bin).args(["run", "--quiet", "--out"]).arg(&out).arg(&scene).output().unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert!(err.contains("`time.macro_step`: 0.329 ps is above the PD body's stable limit"), "{err}");
    let forced = std::process::Command::new(bin).args(["run", "--quiet", "--force", "--out"]).arg(&out).arg(&scene).output().unwrap();
    let err = String::from_utf8_lossy(&forced.stderr);
    eprintln!("{err}");
    assert_eq!(forced.status.code(), Some(1), "{err}");
    // The PD guard stops it inside LAMMPS's callback; the error names the step and the point.
    assert!(err.contains("peridynamics blew up at step") && err.contains("point"), "{err}");
    assert!(!err.contains("NaN") && !err.contains("inf"), "{err}");
    assert!(!out.exists(), "a blown-up run must not leave a run directory");
}

#[test]
fn a_many_body_potential_is_refused_by_the_coupled_run_with_the_reason() {
    // EAM puts a surface force on T's last atom in the perfect lattice; the interface bond
    // does not carry it. The refusal names the field, the force and what to do instead.
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("configs/wave1d.toml")
        .unwrap()
        .replace("pair_style = \"morse 4.317\"", "pair_style = \"eam/alloy\"")
        .replace("pair_coeff = [\"* * 0.0965 2.71 2.878\"]", "pair_coeff = [\"* * AlCu.eam.alloy Al\"]")
        .replace("analytic = { kind = \"morse\", d = 0.0965, a = 2.71, r0 = 2.878, cutoff = 4.317 }", "cauchy_born = \"lammps\"")
        .replace("a0 = 2.878", "a0 = 2.587076");
    let scene = tmp.path().join("eam.toml");
    std::fs::write(&scene, text).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_peribridge"))
        .args(["run", "--quiet", "--out"])
        .arg(tmp.path().join("run"))
        .arg(&scene)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("`material.pair_style`") && err.contains("on T's last atom") && err.contains("pad atoms"), "{err}");
    assert!(!tmp.path().join("run").exists());
}
