//! The coupled run's pieces against pure LAMMPS MD of the same chain.

use std::path::Path;

use peribridge::coupling::{Coupler, TransitionZone};
use peribridge::initial::initial_state;
use peribridge::lammps::{Lammps, Tag};
use peribridge::output::summary::Summary;
use peribridge::scene::Scene;

/// `command` on LAMMPS, with the zone's step lent to its callback if there is a zone.
fn command(lmp: &mut Lammps, zone: &mut Option<(TransitionZone, Coupler)>, command: &str) {
    match zone {
        Some((z, c)) => c.lend(lmp, z, None, |l| l.command(command)).unwrap().unwrap(),
        None => lmp.command(command).unwrap(),
    }
}

fn wave1d() -> Scene {
    Scene::load(Path::new("configs/wave1d.toml")).unwrap()
}

/// Displacements of the whole wave1d chain at each of `stops` (MD steps), with the sites in
/// `block` (5-atom cells) moved by peribridge as MMMD supercells, or none.
fn chain_run(block: Option<std::ops::Range<usize>>, atomwise: bool, gear: bool, stops: &[u64]) -> Vec<Vec<f64>> {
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
    let mut zone = match &block {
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
                        vec![s.mass(); 5],
                        idx.iter().map(|&i| x0[i]).collect(),
                        idx.iter().map(|&i| v0[i]).collect(),
                    )
                })
                .collect();
            let zone = TransitionZone::builder(1, cells, s.time.md_step).atomwise(atomwise).gear(gear).build().unwrap();
            let a: Vec<Tag> = (0..n).filter(|i| !r.contains(i)).map(|i| i as Tag + 1).collect();
            let coupler = Coupler::attach(&mut lmp, &zone, &a).unwrap();
            Some((zone, coupler))
        }
    };
    command(&mut lmp, &mut zone, "run 0 post no");
    let mut out = Vec::new();
    let mut step = 0;
    for &stop in stops {
        command(&mut lmp, &mut zone, &format!("run {} pre no post no", stop - step));
        step = stop;
        let x = lmp.gather("x", 3).unwrap();
        let mut u: Vec<f64> = (0..n).map(|i| x[3 * i] - sites[i][0]).collect();
        if let (Some((z, _)), Some(r)) = (&zone, &block) {
            for c in 0..z.cells().len() {
                for (k, x) in z.positions(c, &x).iter().enumerate() {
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
    // differing from Cartesian Verlet by O(Δt³ φ̇ S̈) per step) and atom by atom by LAMMPS (the
    // coupled run's default for free single-rate cells).
    let stops = [10_000, 20_000, 30_000];
    let md = chain_run(None, true, false, &stops);
    // (atom by atom, Gear): the cells' own variables by velocity Verlet, atom by atom, and φ, S
    // by the paper's Gear predictor–corrector (r by Verlet).
    for (atomwise, gear) in [(false, false), (true, false), (false, true)] {
        let mmmd = chain_run(Some(600..650), atomwise, gear, &stops);
        for (k, (a, b)) in md.iter().zip(&mmmd).enumerate() {
            let umax = a.iter().fold(0.0f64, |m, u| m.max(u.abs()));
            let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            eprintln!("atom by atom {atomwise}, Gear {gear}, t = {} ps: max |u − u_MD| / max |u| = {:.3e}", stops[k] / 1000, err / umax);
            assert!(err <= 1e-6 * umax, "t = {} ps: {err:e} vs max |u| {umax:e}", stops[k] / 1000);
        }
    }
}

/// The largest force of each kind (what, index, eV/Å) when the whole coupled chain of `text`
/// (a scene with one time step for all, so that every force is the physical one) is under the
/// uniform strain u = ε X, and the bond tension P at that strain. Exempt: the free ends, which
/// carry the applied traction — A's first `skip` atoms (a relaxed surface responds to strain
/// over a few atoms) and the last two PD points (the correspondence model's surface: 1.5 P and
/// −0.5 P).
fn patch_test(text: &str, skip: usize, eps: f64) -> (Vec<(&'static str, usize, f64)>, f64) {
    let s = Scene::parse(&text.replace("macro_step = 0.006", "macro_step = 0.001")).unwrap();
    assert_eq!(s.md_steps_per_macro(), 1);
    let g = peribridge::md::reference_geometry(&s).unwrap();
    // M's points sit on the perfect lattice (a relaxed reference moves the atoms only): the
    // strain of M's sites is taken from there, so that the PD field is exactly uniform.
    let perfect = s.geometry();
    let u0: Vec<[f64; 3]> = g
        .sites
        .iter()
        .zip(&perfect.sites)
        .map(|(r, p)| [eps * if r.region == peribridge::scene::Region::Macro { p.x[0] } else { r.x[0] }, 0.0, 0.0])
        .collect();
    let v0 = vec![[0.0; 3]; u0.len()];
    let mut c = peribridge::run::coupled::Coupled::new(&s, g.clone(), &u0, &v0, false).unwrap();
    c.lammps(|l| l.command("run 0 post no")).unwrap().unwrap();
    let f = c.lmp.gather("f", 3).unwrap();
    let mut worst: Vec<(&str, usize, f64)> = Vec::new();
    let mut check = |what: &'static str, i: usize, v: f64| match worst.iter_mut().find(|w| w.0 == what) {
        Some(w) if v.abs() > w.2.abs() => *w = (what, i, v),
        Some(_) => {}
        None => worst.push((what, i, v)),
    };
    for (k, &i) in c.lmp_sites.iter().enumerate() {
        if g.sites[i].region == peribridge::scene::Region::Atomistic && k >= skip {
            check("A atom", k, f[3 * k]);
        }
    }
    let z = &c.zone;
    let cells = z.cells();
    // The cells' rms |S| = √(J/M): the lever that turns φ̈ J into a force.
    let rms = (cells[0].j0[0][0] / cells[0].total_mass).sqrt();
    for (cell, sc) in cells.iter().enumerate() {
        let fs = &z.forces(cell, &f);
        for (a, fa) in fs.iter().enumerate() {
            check("T atom (with the join's force)", 5 * cell + a, fa[0]);
        }
        // The cell's generalised forces: M r̈ and φ̈ J / rms |S| (in eV/Å).
        let acc = sc.accelerations(fs);
        check("cell M r̈", cell, acc.r[0] * sc.total_mass / 9648.533);
        check("cell φ̈ J / |S|", cell, acc.phi[0][0] * sc.j0[0][0] / 9648.533 / rms);
    }
    let side = &c.side;
    let n = side.body.len();
    for a in (0..n - 2).filter(|&a| side.free(a)) {
        check("PD point", a, side.body.force()[a][0] + side.interface_force(a)[0]);
    }
    let mut strain = [[0.0; 3]; 3];
    strain[0][0] = eps;
    let tension = side.body.material().stress(&strain)[0][0];
    (worst, tension)
}

/// wave1d with the join `interface` (and its pad atoms); the ghost joins on M's uniform grid.
fn with_join(text: &str, interface: &str) -> String {
    assert!(text.contains("[peridynamics]"));
    let text = text.replace("[peridynamics]", &format!("[coupling]\ninterface = \"{interface}\"\n\n[peridynamics]"));
    let text = if interface == "bond" { text } else { ungraded(&text) };
    text.replace("name = \"wave1d\"", &format!("name = \"wave1d-{interface}\""))
}

/// A shipped 1-D scene without its graded junction: M's uniform grid up to T.
fn ungraded(text: &str) -> String {
    assert!(text.contains("\ngrading = "));
    text.lines().filter(|l| !l.starts_with("grading = ")).map(|l| format!("{l}\n")).collect()
}

#[test]
fn uniform_strain_puts_no_force_on_any_atom_cell_or_point() {
    // u = ε X over the whole coupled wave1d chain (A, the 40-cell T with its absorber, M),
    // joined by the interface bond and by the displacement join, and the EAM chain of
    // wave1d-eam by the displacement join with its 5 pad atoms.
    // ε = 1 %: positions of up to 3600 Å carry 1e-13 Å of round-off, i.e. ~3e-13 eV/Å of force
    // in the Morse chain and ~6e-12 in the 12× stiffer EAM chain; 1e-10 of the tension at this
    // strain (4e-12 and 5e-11 eV/Å) is above that floor. The relaxed EAM surface answers the
    // strain over its first atoms: its relaxation falls tenfold every 10 atoms (0.14 Å at the
    // end, 2e-5 Å at atom 20), and so do its forces (4e-6 eV/Å at atom 20); A is checked from
    // atom 100 on. A relaxed reference keeps minimize's own residual force at any strain (2e-9
    // eV/Å at the edge of its relaxed layer, md::RELAX_DEPTH): the bound adds what each kind
    // carries at ε = 0.
    let wave1d = std::fs::read_to_string("configs/wave1d.toml").unwrap();
    let eam = std::fs::read_to_string("configs/wave1d-eam.toml").unwrap();
    for (name, text, skip) in [
        ("bond, graded junction", wave1d.clone(), 1),
        ("bond, uniform M", ungraded(&wave1d), 1),
        ("displacement", with_join(&wave1d, "displacement"), 1),
        ("EAM, displacement", eam, 100),
    ] {
        let (worst, tension) = patch_test(&text, skip, 1e-2);
        let (reference, _) = patch_test(&text, skip, 0.0);
        for (what, i, v) in &worst {
            let residual = reference.iter().find(|w| w.0 == *what).map_or(0.0, |w| w.2.abs());
            let tol = 1e-10 * tension + residual;
            eprintln!("{name}: largest under uniform strain: {what} {i}: {v:.3e} (tension {tension:.3e} eV/Å; {residual:.1e} at ε = 0)");
            assert!(v.abs() <= tol, "{name}: {what} {i}: {v:e} > {tol:e}");
        }
    }
}

#[test]
fn the_traction_join_loads_the_last_cell_under_uniform_strain() {
    // docs/design.md section 2: a traction on r_α alone does no work on φ_α (Eqs. 9, 14), so a loaded cell
    // face contracts. Under uniform strain T's last atom lacks its right bond (−P) and the
    // traction P is spread over the cell's five atoms: that atom keeps −0.8 P, which no other
    // force balances; M's side has no ghost force.
    let wave1d = std::fs::read_to_string("configs/wave1d.toml").unwrap();
    let (worst, tension) = patch_test(&with_join(&wave1d, "traction"), 1, 1e-2);
    let get = |what: &str| worst.iter().find(|w| w.0 == what).unwrap().2;
    let (atom, r, pd) = (get("T atom (with the join's force)"), get("cell M r̈"), get("PD point"));
    eprintln!("traction join under uniform strain: T atom {atom:.4e}, cell M r̈ {r:.3e}, PD point {pd:.3e} (tension {tension:.4e} eV/Å)");
    assert!((atom.abs() / tension - 0.8).abs() < 1e-3, "T's last atom: {atom:e}");
    assert!(r.abs() <= 1e-10 * tension && pd.abs() <= 1e-10 * tension, "r: {r:e}, PD: {pd:e}");
}

/// wave1d-nofilter for `duration` ps with the macro step `macro_step` (0.006: the paper's
/// schedule, with Δt_r = Δt_φ = 2 fs for the transition cells; otherwise that step for all),
/// the cells' φ and S advanced by `integrator`, sampled every 0.3 ps.
fn long_run(macro_step: &str, integrator: &str, duration: &str) -> peribridge::output::summary::Metrics {
    let text = std::fs::read_to_string("configs/wave1d-nofilter.toml").unwrap();
    let one_step = "transition = { r = 0.001, phi = 0.001, s = 0.001 }";
    assert!(text.contains(one_step));
    let transition = if macro_step == "0.006" {
        format!("transition = {{ r = 0.002, phi = 0.002, s = 0.001, integrator = \"{integrator}\" }}")
    } else {
        format!("transition = {{ r = {macro_step}, phi = {macro_step}, s = {macro_step}, integrator = \"{integrator}\" }}")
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
    let opts = peribridge::output::RunOptions { out: Some(tmp.path().join("run")), force: false, progress: false, setup_only: false };
    peribridge::run::run(&s, &opts).unwrap().summary().unwrap().metrics.clone()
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
    // The paper's Gear predictor–corrector for φ and S (the option `gear`) meets the same bound
    // on its schedule: its lack of symplecticity does not show in 300 ps of this pulse
    // (measured 3.5e-5 against 3.8e-5).
    for (dt_m, integrator, bound, p_bound) in
        [("0.001", "impulse", 1e-5, 1e-10), ("0.006", "impulse", 1e-4, 1e-5), ("0.006", "gear", 1e-4, 1e-5)]
    {
        let m = long_run(dt_m, integrator, "300.0");
        let (drift, p) = (m.energy_drift, m.momentum_relative.unwrap());
        eprintln!("Δt_m = {dt_m} ps, {integrator}: energy drift over 300 ps {drift:.3e}, |Σ m v| / Σ m |v| = {p:.1e}");
        assert!(drift <= bound, "Δt_m = {dt_m}: drift {drift:e} > {bound:e}");
        assert!(p <= p_bound, "momentum {p:e}");
    }
}

/// Runs `s` coupled and as its pure-MD baseline: ε_res of both at each of `times` (ps, of
/// `output.residual_times`), and macro_error at `profile` Δt_m.
fn coupled_and_md(s: &Scene, times: [f64; 2], profile: u64) -> ([(f64, f64); 2], f64) {
    let tmp = tempfile::tempdir().unwrap();
    let opts = |d: &str| peribridge::output::RunOptions { out: Some(tmp.path().join(d)), force: false, progress: false, setup_only: false };
    let coupled = peribridge::run::run(s, &opts("coupled")).unwrap();
    let base = peribridge::baseline::run(s, &opts("baseline")).unwrap();
    let res = |o: &peribridge::run::Outcome, t: f64| o.summary().unwrap().metrics.residual_energy_at(t).unwrap();
    let residuals = times.map(|t| (res(&coupled, t), res(&base, t)));
    let errors = peribridge::compare::compare(&coupled.dir, &base.dir).unwrap();
    // compare's summary.json reads back as the run's, with the macro error added.
    let mut recorded = Summary::read(&coupled.dir).unwrap();
    assert_eq!(recorded.metrics.macro_error, Some(errors.iter().map(|&(step, e)| (step, e.value())).collect()));
    assert_eq!(recorded.metrics.macro_error_baseline.as_deref(), Some(base.dir.as_path()));
    (recorded.metrics.macro_error, recorded.metrics.macro_error_baseline) = (None, None);
    assert_eq!(recorded.to_json().unwrap(), coupled.summary().unwrap().to_json().unwrap());
    let e = errors.iter().find(|e| e.0 == profile).unwrap().1.value().expect("the baseline's M moves");
    eprintln!(
        "{}: ε_res {} ps: {:.3e} (MD {:.3e}); {} ps: {:.3e} (MD {:.3e}); e_M({profile}) = {e:.3e}",
        s.name, times[0], residuals[0].0, residuals[0].1, times[1], residuals[1].0, residuals[1].1
    );
    (residuals, e)
}

#[test]
fn wave1d_leaves_no_more_in_a_than_pure_md_and_matches_it_in_m() {
    // The bounds: ε_res(30 ps) − ε_res,MD(30 ps) ≤ 1e-3 and e_M(5000 Δt_m) ≤ 2 %.
    // At 50 ps, when the pulse has left A in pure MD (4.6e-6), the coupled run keeps the
    // reflection of the T | M junction: 1.5e-3 with M's uniform grid up to T, 3.3e-4 with the
    // graded junction and G = 4/3 (issue 16: ≤ 5e-4; docs/coupling.md, "The junction floor").
    let ([(c30, b30), (c50, b50)], e5000) = coupled_and_md(&wave1d(), [30.0, 50.0], 5000);
    assert!(c30 - b30 <= 1e-3, "ε_res(30) excess {}", c30 - b30);
    assert!(c50 - b50 <= 5e-4, "ε_res(50) excess {}", c50 - b50);
    assert!(e5000 <= 0.02, "macro error {e5000}");
}

#[test]
fn the_papers_joins_conserve_or_pass_the_patch_test_but_not_both() {
    // The measured facts of docs/design.md section 2, against this code: over wave1d-nofilter's 50 ps (one time
    // step for all, so that Verlet's own fluctuation is 2e-6) the traction join conserves the
    // energy like the bond (≤ 1e-5; its ghost force is the previous test) and the displacement
    // join, which passes the patch test, does not: it changes the total by percents.
    let text = std::fs::read_to_string("configs/wave1d-nofilter.toml").unwrap();
    let one_step = "macro_step = 0.006";
    assert!(text.contains(one_step) && text.contains("name = \"wave1d-nofilter\""));
    let text = text.replace(one_step, "macro_step = 0.001").replace("name = \"wave1d-nofilter\"", "name = \"wave1d\"");
    let tmp = tempfile::tempdir().unwrap();
    let mut balance = Vec::new();
    for join in ["bond", "traction", "displacement"] {
        let s = Scene::parse(&with_join(&text, join)).unwrap();
        let opts = peribridge::output::RunOptions { out: Some(tmp.path().join(join)), force: false, progress: false, setup_only: false };
        let m = peribridge::run::run(&s, &opts).unwrap().summary().unwrap().metrics.clone();
        let b = m.energy_balance.unwrap();
        eprintln!("{join} join: energy balance over 50 ps {b:.3e}, ε_res(50) = {:.3e}", m.residual_energy_at(50.0).unwrap());
        balance.push(b);
    }
    assert!(balance[0] <= 1e-5 && balance[1] <= 1e-5, "bond {:e}, traction {:e}", balance[0], balance[1]);
    assert!(balance[2] >= 1e-2, "displacement join {:e}", balance[2]);
}

/// wave1d-eam (EAM aluminium, displacement join) and its pure-MD baseline: ε_res at wave1d's
/// two times and macro_error at its 5000 Δt_m, all scaled by the EAM chain's 3.27× faster
/// waves.
#[test]
fn wave1d_eam_couples_through_pad_atoms_and_matches_its_own_md() {
    // The bounds of wave1d's test 4 (ε_res(30 ps) excess ≤ 1e-3, e_M ≤ 2 %) at the same stages
    // of the pulse's journey. The 15.27 ps excess is the displacement join's: it is not
    // conservative (≈ 3 % of the energy; previous test), measured ≈ 4.5e-3, bounded at 1e-2.
    let s = Scene::load(Path::new("configs/wave1d-eam.toml")).unwrap();
    let ([(c1, b1), (c2, b2)], e) = coupled_and_md(&s, [9.18, 15.27], 1527);
    assert!(c1 - b1 <= 1e-3, "ε_res(9.18) excess {}", c1 - b1);
    assert!(c2 - b2 <= 1e-2, "ε_res(15.27) excess {}", c2 - b2);
    assert!(e <= 0.02, "macro error {e}");
}

#[test]
fn too_few_pad_atoms_for_eam_are_refused_naming_the_field() {
    // EAM reaches two cutoffs (13.4 Å, 5 atoms) from T's last atom; 2 pad atoms leave T's end
    // with a surface force, which the run names before writing anything.
    let text = std::fs::read_to_string("configs/wave1d-eam.toml").unwrap();
    assert!(text.contains("pad_atoms = 5"));
    let err = refused(&text.replace("pad_atoms = 5", "pad_atoms = 2"));
    assert!(err.contains("`coupling.pad_atoms`: 2:") && err.contains("do not cover the potential's reach"), "{err}");
}

#[test]
fn the_absorber_passes_what_pd_carries_and_takes_what_it_cannot() {
    // Linear packets (1e-4 Å). PD's top frequency 2c/h is the MD chain's at kh ≈ 2.0.
    let base = Scene::load(Path::new("configs/wavepacket1d.toml")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let points = peribridge::rk::sweep(
        &base,
        &[0.6, 0.9, 2.4],
        &[peribridge::scene::FilterKind::Absorber],
        &[],
        false,
        &tmp.path().join("rk"),
        false,
    )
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

/// `peribridge run` of the scene `text`, which must be refused as bad input (exit 2) before
/// anything is written: its error message.
fn refused(text: &str) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_peribridge"))
        .args(["run", "--quiet", "--out"])
        .arg(tmp.path().join("run"))
        .arg(&scene)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(!tmp.path().join("run").exists());
    err
}

#[test]
fn a_many_body_potential_is_refused_by_the_bond_join_with_the_reason() {
    // EAM puts a surface force on T's last atom in the perfect lattice; the interface bond
    // does not carry it. The refusal names the field, the force and what to do instead.
    let text = std::fs::read_to_string("configs/wave1d.toml")
        .unwrap()
        .replace("pair_style = \"morse 4.317\"", "pair_style = \"eam/alloy\"")
        .replace("pair_coeff = [\"* * 0.0965 2.71 2.878\"]", "pair_coeff = [\"* * AlCu.eam.alloy Al\"]")
        .replace("analytic = { kind = \"morse\", d = 0.0965, a = 2.71, r0 = 2.878, cutoff = 4.317 }", "cauchy_born = \"lammps\"")
        .replace("a0 = 2.878", "a0 = 2.587075964");
    let err = refused(&text);
    assert!(err.contains("`material.pair_style`") && err.contains("on T's atom") && err.contains("pad atoms"), "{err}");
}
