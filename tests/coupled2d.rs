//! The 2-D coupled run (seam join, M as the Cauchy–Born triangle mesh) through LAMMPS, on
//! wave2d-small, against physics and against pure-MD LAMMPS runs of the same rectangle.

use std::path::{Path, PathBuf};
use std::process::Command;

use peribridge::coupling::seam::macro_mesh;
use peribridge::coupling::{Coupler, TransitionZone};
use peribridge::initial::initial_state;
use peribridge::lammps::Tag;
use peribridge::run::coupled::Coupled;
use peribridge::scene::{Region, Scene};

fn small_text() -> String {
    std::fs::read_to_string("configs/wave2d-small.toml").unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("peribridge-coupled2d-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_peribridge"))
}

/// (a) Under uniform H every A/T atom (LAMMPS's force plus the join's) and every M point but
/// the domain's free outer ring has no force, to 1e-10 of φ''(a0) a0 |H|.
#[test]
fn patch_test_through_lammps() {
    let s = Scene::parse(&small_text()).unwrap();
    let g = s.geometry();
    let (d, a) = (0.0965, 2.71);
    let scale_per_h = 2.0 * d * a * a * s.lattice.a0;
    let mut report = Vec::new();
    for (name, h) in [("xx", [[1e-3, 0.0], [0.0, 0.0]]), ("yy", [[0.0, 0.0], [0.0, 1e-3]]), ("xy", [[0.0, 1e-3], [0.0, 0.0]])] {
        let u0: Vec<[f64; 3]> =
            g.sites.iter().map(|s| [h[0][0] * s.x[0] + h[0][1] * s.x[1], h[1][0] * s.x[0] + h[1][1] * s.x[1], 0.0]).collect();
        let v0 = vec![[0.0; 3]; u0.len()];
        let mut c = Coupled::new(&s, g.clone(), &u0, &v0, false).unwrap();
        c.lammps(|l| l.command("run 0 post no")).unwrap().unwrap();
        let f = c.lmp.gather("f", 3).unwrap();
        let bound = 1e-10 * scale_per_h * 1e-3;
        let (mut atoms, mut points) = (0.0f64, 0.0f64);
        for k in 0..c.lmp_sites.len() {
            atoms = atoms.max(f[3 * k].hypot(f[3 * k + 1]));
        }
        let side = &c.side;
        let join: Vec<usize> = side.join_points().to_vec();
        let outer = macro_mesh(side.body.x(), 3.0 * s.lattice.a0, [0.0; 2]).unwrap().boundary_nodes(side.body.len());
        let mut checked = 0;
        for (p, &rim) in outer.iter().enumerate() {
            // M's outermost ring (fewer than six triangles, off the seam) carries the traction.
            if rim && !join.contains(&p) {
                continue;
            }
            let (fb, fi) = (side.body.force()[p], side.interface_force(p));
            points = points.max((fb[0] + fi[0]).hypot(fb[1] + fi[1]));
            checked += 1;
        }
        assert!(checked > 0 && !join.is_empty());
        report.push(format!("{name}: atoms {:.2e}, points {:.2e} of the bond scale", atoms / (bound * 1e10), points / (bound * 1e10)));
        assert!(atoms <= bound && points <= bound, "{name}: atoms {atoms:e}, points {points:e} eV/Å, bound {bound:e}");
        // The region really is A ∪ T against M.
        assert!(c.lmp_sites.iter().all(|&i| g.sites[i].region != Region::Macro));
    }
    eprintln!("{}", report.join("\n"));
}

fn energy_rows(dir: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
    text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect()
}

fn drift(rows: &[Vec<f64>]) -> f64 {
    let e0 = rows[0][4];
    rows.iter().map(|r| ((r[4] - e0) / e0).abs()).fold(0.0, f64::max)
}

fn run_both(text: &str, name: &str) -> (PathBuf, PathBuf) {
    let scene = tmp(&format!("{name}.toml"));
    std::fs::write(&scene, text).unwrap();
    let (run, base) = (tmp(&format!("{name}-run")), tmp(&format!("{name}-base")));
    for (mode, out) in [("run", &run), ("baseline", &base)] {
        let o = bin().args([mode, scene.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{mode}: {}", String::from_utf8_lossy(&o.stderr));
    }
    (run, base)
}

/// wave2d-small widened so that M resolves the pulse: A of 60 × 60 atoms, 60 × 60 cells, a
/// smooth Gaussian (no modulation) of σ = 40 Å = 4.6 h. Its spectrum e^{−k²σ²/2} falls to 1e-2
/// by kh = 3h/σ = 0.65, where the mesh's phase error is below 1 % (docs/join2d.md); shipped
/// wave2d-small's σ = 16 Å = 1.9 h reaches kh ≈ 1.6, and its 8 Å modulation kh ≈ 6.8, which no
/// mesh of spacing h carries (e_M 12–21 % there, by resolution, not by the join).
fn resolved_text(duration: f64, profiles: &str) -> String {
    let mut text = small_text();
    for (old, new) in [
        ("atomistic = [30, 30]", "atomistic = [60, 60]".to_string()),
        ("macro_points = [24, 24]", "macro_points = [60, 60]".to_string()),
        ("sigma = 16.0", "sigma = 40.0".to_string()),
        ("modulation = 0.08", "modulation = 0.0".to_string()),
        ("wavelength = 8.0", "wavelength = 20.0".to_string()),
        ("cutoff = 48.0", "cutoff = 120.0".to_string()),
        ("duration = 2.0", format!("duration = {duration:?}")),
        ("profiles = [0, 125, 250]", format!("profiles = {profiles}")),
    ] {
        assert!(text.contains(old), "{old}");
        text = text.replacen(old, &new, 1);
    }
    text
}

/// (b) Without absorber, the coupled run's total energy over 20 ps against the pure-MD
/// baseline's own variation over the same time (the bound: twice it). With M stepped
/// every MD step the two are the same integrator error of the same waves: the bound is 2×
/// (measured on wave2d-small over 10 ps: equal to five digits, 1.38346e-4 against 1.38345e-4).
/// At the paper's Δt_m = 8 Δt_a, r-RESPA adds M's own Verlet error, (ω Δt_m)²/8 ≈ 1.2e-4 of M's
/// share for its kh ≈ 0.5 waves (ω ≈ 3.8 rad/ps): measured 2.05× the baseline's; asserted there
/// against Verlet's bound (ω_max Δt)²/4 = 8.5e-4 (ω_max = 58.4 rad/ps of the lattice with the
/// seam's nodes, docs/join2d.md section 10) and 3×. The pulse reaches the free edges at ~2 ps
/// and rings in the whole domain after that, so 20 ps loads the join from every angle.
#[test]
fn energy_is_conserved_like_pure_md() {
    let paper = resolved_text(20.0, "[0]").replace("kind = \"absorber\"", "kind = \"none\"");
    let (run, base) = run_both(&paper, "energy");
    let (every_step, _) = run_both(&paper.replace("macro_step = 0.008", "macro_step = 0.001"), "energy-1fs");
    let db = drift(&energy_rows(&base));
    let (dc, d1) = (drift(&energy_rows(&run)), drift(&energy_rows(&every_step)));
    eprintln!("max |E(t) - E(0)|/E(0) over 20 ps: pure MD {db:.5e}; coupled, M every MD step {d1:.5e} ({:.3}×), at Δt_m = 8 Δt_a {dc:.3e} ({:.2}×)", d1 / db, dc / db);
    assert!(d1 <= 2.0 * db, "M every MD step: {d1:e} against pure MD {db:e}");
    let verlet = (58.4f64 * 0.001).powi(2) / 4.0;
    assert!(dc <= verlet && dc <= 3.0 * db, "Δt_m = 8 Δt_a: {dc:e} against pure MD {db:e}, Verlet bound {verlet:e}");
}

/// (c) e_M against the run's own baseline. At 0.8 and 1.2 ps the pulse's ring (radius ≈ c t =
/// 50–80 Å) is still inside A ∪ T (±90 Å) and M holds its leading tail: e_M 0.66 %, 1.13 %
/// (bound 3 %, the for wave2d; 1.45 % with the lumped mass). At 2.4 ps the ring has
/// crossed the seam into M (radius ≈ 153 Å) and its front has met the free edge (259 Å):
/// e_M 4.74 % (10.4 % with the lines cut at the free edge, 16.4 % with the lumped mass and no
/// rim mass; docs/join2d.md sections 13–16). That is M's resolution of this
/// σ = 4.6 h pulse and the free edge (docs/coupling.md, "What is left of e_M"), NOT the issue's
/// 3 %: asserted only as a guard against it getting worse (bound 0.08, which the cut line ends
/// failed).
#[test]
fn macro_error_against_the_baseline() {
    let (run, base) = run_both(&resolved_text(2.4, "[0, 100, 150, 300]"), "em");
    let o = bin().args(["compare", run.to_str().unwrap(), base.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let e = &summary["metrics"]["macro_error"];
    eprintln!("e_M: {e}");
    for (step, bound) in [("100", 0.03), ("150", 0.03), ("300", 0.08)] {
        let v = e[step].as_f64().unwrap();
        assert!(v < bound, "e_M at {step} Δt_m = {v} (bound {bound})");
    }
}

/// (d) What the 2-D coupled run does not build is refused, exit 2, naming the field.
#[test]
fn refuses_what_2d_does_not_build() {
    let t = small_text();
    let cases = [
        (t.replace("kind = \"absorber\"", "kind = \"frozen\""), "filter.kind", "frozen filter is built in 1-D only"),
        (t.replace("[filter]", "[coupling]\ninterface = \"bond\"\n\n[filter]"), "coupling.interface", "1-D join"),
        (
            t.replace("[filter]", "[peridynamics]\nstabilization = 1.3333\n\n[filter]"),
            "peridynamics.stabilization",
            "Cauchy–Born triangle mesh",
        ),
        (
            t.replace("[filter]", "[peridynamics]\ninfluence = \"gaussian\"\n\n[filter]"),
            "peridynamics.influence",
            "Cauchy–Born triangle mesh",
        ),
        (
            t.replace("transition = { r = 0.001, phi = 0.001, s = 0.001 }", "transition = { r = 0.001, phi = 0.004, s = 0.001 }"),
            "time.transition",
            "multi-rate",
        ),
        // The seam's own refusals, now made before anything is built, so that `check` says them
        // too (the outside tester's session-9 finding).
        (
            t.replace("cell = [3, 3]", "cell = [3, 2]").replace("macro_points = [24, 24]", "macro_points = [24, 35]"),
            "regions.cell",
            "2-D cells must be n × n atoms",
        ),
        (
            t.replace("\"morse 4.317\"", "\"morse 6.0\"").replace("cutoff = 4.317", "cutoff = 6.0"),
            "material.pair_style",
            "nearest neighbours only",
        ),
        (
            t.replace("[filter]", "[coupling]\ndispersion = \"lines\"\n\n[filter]")
                .replace("atomistic = [30, 30]", "atomistic = [0, 0]")
                .replace("transition_cells = 2", "transition_cells = 0")
                .replace("filter_cells = 2", "filter_cells = 0")
                .replace("kind = \"absorber\"", "kind = \"none\""),
            "coupling.dispersion",
            "pure-PD",
        ),
    ];
    // wave1d's graded junction is the bond join's: left out, so that the 2-D join is what is refused.
    let wave1d = std::fs::read_to_string("configs/wave1d.toml").unwrap();
    let grading = wave1d.lines().find(|l| l.starts_with("grading")).expect("wave1d's grading");
    let wave1d = wave1d.replace(grading, "");
    let seam1d = wave1d.replace("[peridynamics]", "[coupling]\ninterface = \"seam\"\n\n[peridynamics]");
    let mass1d = wave1d.replace("[peridynamics]", "[coupling]\ndispersion = \"lines\"\n\n[peridynamics]");
    assert!(seam1d != wave1d && mass1d != wave1d);
    let one_d = [(seam1d, "coupling.interface", "2-D join"), (mass1d, "coupling.dispersion", "2-D mesh")];
    for (k, (text, field, why)) in cases.iter().chain(one_d.iter()).enumerate() {
        let scene = tmp(&format!("bad{k}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = tmp(&format!("bad{k}-run"));
        let o = bin().args(["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{field}: {err}");
        assert!(err.contains(&format!("`{field}`")) && err.contains(why), "{field}: {err}");
        // `check` says so (exit 0: the baseline runs the scene), and a sweep refuses such a
        // variant before anything runs (the outside tester found both silent).
        // (A scene no mode runs is refused by `check` itself: exit 2.)
        let o = bin().args(["check", scene.to_str().unwrap()]).output().unwrap();
        let (said, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        let told = if o.status.success() {
            said.contains("`peribridge run` refuses it") && said.contains(why)
        } else {
            o.status.code() == Some(2) && err.contains(why)
        };
        assert!(told, "check, {field}: {said}{err}");
    }
    let sweep_out = tmp("sweep-frozen");
    let o = bin()
        .args(["sweep", "configs/wave2d-small.toml", "--vary", "filter.kind=absorber,frozen", "--out", sweep_out.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("sweep variant 2") && err.contains("`filter.kind`"), "{err}");
    assert!(!sweep_out.exists(), "the sweep wrote {}", sweep_out.display());
}

/// The E_A/E0 of a run at `t` ps.
fn residual_at(dir: &Path, t: &str) -> f64 {
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    summary["metrics"]["residual_energy_at"][t].as_f64().unwrap()
}

/// (e) The absorber takes out what M cannot carry, and only that. Eq. (33)'s radial field
/// u(r) r̂ has u(0) = A: a point source whose core holds 46 % of the initial energy within 5 Å
/// of the centre (the lattice sum, docs/coupling.md), radiated at the lattice's own scale,
/// above M's top frequency (ω_max/3). Without the absorber the seam reflects it and it stays in
/// A ∪ T: on this scene (the resolved one with M 90 cells wide, so that the free edges'
/// echo is still outside A at 4 ps) E_A(4 ps)/E0 is 0.23 against pure MD's 0.048. With the
/// absorber on T's 2 cells the excess is 6.8e-3 (wave2d: 3.4e-3 at 10 ps). Bounds: 1e-2 with it
/// (the wave2d target is 5e-3; this scene's T is 2 cells, wave2d's 5) and at least
/// 0.1 without (the test sees the absorber do the work).
#[test]
fn the_absorber_takes_what_m_cannot_carry() {
    let text = resolved_text(4.0, "[0]").replace("macro_points = [60, 60]", "macro_points = [90, 90]") + "residual_times = [4.0]\n";
    let none = text.replace("kind = \"absorber\"", "kind = \"none\"");
    assert_ne!(none, text);
    let (run, base) = run_both(&text, "absorber");
    let scene = tmp("absorber-none.toml");
    std::fs::write(&scene, &none).unwrap();
    let free = tmp("absorber-none-run");
    assert!(bin().args(["run", "--quiet", scene.to_str().unwrap(), "--out", free.to_str().unwrap()]).status().unwrap().success());
    let md = residual_at(&base, "4");
    let (with, without) = (residual_at(&run, "4") - md, residual_at(&free, "4") - md);
    eprintln!("E_A(4 ps)/E0: pure MD {md:.4}; excess with the absorber {with:.3e}, without {without:.3e}");
    assert!(with.abs() <= 1e-2, "with the absorber: excess {with}");
    assert!(without >= 0.1, "without the absorber: excess {without} (the scene no longer tests the absorber)");
}

/// A 2-D run killed after a checkpoint resumes (its fields are files in the partial directory,
/// not checkpoint entries: the outside tester found every 2-D scene with a profile before its
/// checkpoint stranded) and ends with the uninterrupted run's figures.
#[test]
fn a_killed_2d_run_resumes_to_the_same_figures() {
    let text = small_text()
        .replace("duration = 2.0", "duration = 20.0")
        .replace("profiles = [0, 125, 250]", "profiles = [0, 250, 2500]")
        .replace("\n[output]", "\n[output]\ncheckpoint_interval = 0.5");
    let scene = tmp("resume.toml");
    std::fs::write(&scene, text).unwrap();
    let (full, killed) = (tmp("resume-full"), tmp("resume-killed"));
    assert!(bin().args(["run", "--quiet", scene.to_str().unwrap(), "--out", full.to_str().unwrap()]).status().unwrap().success());
    let mut child = bin().args(["run", "--quiet", scene.to_str().unwrap(), "--out", killed.to_str().unwrap()]).spawn().unwrap();
    let partial = killed.parent().unwrap().join(format!(".{}.partial", killed.file_name().unwrap().to_str().unwrap()));
    let t0 = std::time::Instant::now();
    while !partial.join("checkpoint.json").is_file() || !partial.join("field_250.csv").is_file() {
        assert!(t0.elapsed().as_secs() < 60, "no checkpoint after 60 s");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    assert!(!child.wait().unwrap().success(), "the run finished before it was killed");
    let out = bin().args(["run", "--quiet", "--resume", killed.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "resume: {}", String::from_utf8_lossy(&out.stderr));
    let metrics = |d: &Path| -> serde_json::Value {
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()["metrics"].clone()
    };
    let (a, b) = (metrics(&full), metrics(&killed));
    for key in ["residual_energy", "energy_drift", "initial_energy_ev"] {
        let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
        // LAMMPS re-sums six neighbours' forces after the restart: round-off, not more.
        assert!((x - y).abs() <= 1e-9 * x.abs().max(y.abs()), "{key}: {x} against {y}");
    }
    assert!(killed.join("field_2500.csv").is_file() && killed.join("field_0.csv").is_file());
}

/// Displacements of every atom of wave2d-small's whole domain (pure MD in LAMMPS) at each of
/// `stops` (MD steps), with the 3 × 3-atom cells whose centres lie 20–45 Å from the pulse's
/// centre moved by peribridge as MMMD supercells (`block`), integrated in their own variables
/// (`atomwise` false) or atom by atom, at `steps` MD steps per step of r, φ and S.
fn block_run(block: bool, atomwise: bool, steps: [i64; 3], dt: f64, stops: &[u64]) -> Vec<Vec<[f64; 3]>> {
    let text = small_text()
        .replace("md_step = 0.001", &format!("md_step = {dt:?}"))
        .replace("transition = { r = 0.001, phi = 0.001, s = 0.001 }", &format!("transition = {{ r = {dt:?}, phi = {dt:?}, s = {dt:?} }}"));
    let s = Scene::parse(&text).unwrap();
    let g = s.geometry();
    let sites: Vec<[f64; 3]> = g.sites.iter().map(|s| s.x).collect();
    let mut lmp = peribridge::md::open_scene(&s, &sites, 2).unwrap();
    let (u0, v0) = initial_state(&s, &g);
    let n = sites.len();
    let ids: Vec<Tag> = (1..=n as Tag).collect();
    let x0: Vec<[f64; 3]> = sites.iter().zip(&u0).map(|(x, u)| [x[0] + u[0], x[1] + u[1], 0.0]).collect();
    lmp.scatter_subset("x", 3, &ids, &x0.concat()).unwrap();
    lmp.scatter_subset("v", 3, &ids, &v0.concat()).unwrap();
    let centre = {
        let a: Vec<&[f64; 3]> = g.sites.iter().filter(|s| s.region == Region::Atomistic).map(|s| &s.x).collect();
        [0, 1].map(|d| a.iter().map(|x| x[d]).sum::<f64>() / a.len() as f64)
    };
    let in_block = |c: usize| {
        let x = g.cell_centres[c];
        let r = (x[0] - centre[0]).hypot(x[1] - centre[1]);
        (20.0..45.0).contains(&r)
    };
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); g.cell_centres.len()];
    for (i, site) in g.sites.iter().enumerate() {
        members[site.cell].push(i);
    }
    let cells: Vec<Vec<usize>> = (0..members.len()).filter(|&c| block && in_block(c)).map(|c| members[c].clone()).collect();
    let mut zone = if cells.is_empty() {
        lmp.command("fix integrate all nve").unwrap();
        None
    } else {
        assert!(cells.iter().all(|c| c.len() == 9) && cells.len() > 20, "{} cells", cells.len());
        let init = cells
            .iter()
            .map(|idx| {
                (
                    idx.iter().map(|&i| i as Tag + 1).collect(),
                    idx.iter().map(|&i| sites[i]).collect(),
                    vec![s.mass(); idx.len()],
                    idx.iter().map(|&i| x0[i]).collect(),
                    idx.iter().map(|&i| v0[i]).collect(),
                )
            })
            .collect();
        let zone = TransitionZone::builder(2, init, s.time.md_step).atomwise(atomwise).steps(steps).build().unwrap();
        let inside: std::collections::HashSet<usize> = cells.iter().flatten().copied().collect();
        let a: Vec<Tag> = (0..n).filter(|i| !inside.contains(i)).map(|i| i as Tag + 1).collect();
        let coupler = Coupler::attach(&mut lmp, &zone, &a).unwrap();
        Some((zone, coupler))
    };
    // The zone's step lent to LAMMPS's callback while it runs.
    let run = |lmp: &mut peribridge::lammps::Lammps, zone: &mut Option<(TransitionZone, Coupler)>, command: &str| match zone {
        Some((z, c)) => c.lend(lmp, z, None, |l| l.command(command)).unwrap().unwrap(),
        None => lmp.command(command).unwrap(),
    };
    run(&mut lmp, &mut zone, "run 0 post no");
    let (mut out, mut step) = (Vec::new(), 0);
    for &stop in stops {
        run(&mut lmp, &mut zone, &format!("run {} pre no post no", stop - step));
        step = stop;
        let x = lmp.gather("x", 3).unwrap();
        let mut u: Vec<[f64; 3]> = (0..n).map(|i| [x[3 * i] - sites[i][0], x[3 * i + 1] - sites[i][1], 0.0]).collect();
        if let Some((z, _)) = &zone {
            for (c, idx) in cells.iter().enumerate() {
                for (k, xa) in z.positions(c, &x).iter().enumerate() {
                    u[idx[k]] = [xa[0] - sites[idx[k]][0], xa[1] - sites[idx[k]][1], 0.0];
                }
            }
        }
        out.push(u);
    }
    out
}

/// (f) A free 2-D block of MMMD supercells (the 9-atom cells 20–45 Å from the centre, which
/// wave2d-small's pulse crosses in the first 0.5 ps) inside LAMMPS against pure MD of the same
/// atoms, largest |u − u_MD| over the largest |u| at 0.25, 0.5 and 1 ps:
/// - atom by atom through LAMMPS (what a coupled run does with free single-rate cells): 0, MD
///   itself;
/// - in the cells' own variables r, φ, S with one step for all (the 2-D gauge Σ m Ṡ ⊗ S = 0 in
///   use): 6.5e-9, 2.3e-8, 2.7e-8, divided by 4.0–4.1 by halving Δt: second order, as Verlet
///   is, since the half kick to v^n takes the velocity-dependent terms (φ Σ m Ṡ ⊗ Ṡ, φ̇ Ṡ) at
///   v^n by one fixed-point pass (`coupling::zone`, `finish_cells`; taken at v^{n−½} they made
///   it first order, 1.0e-6, 2.3e-6, 2.7e-6). Bound 1e-6 (the issue's), ratio 3.6–4.4;
/// - φ and S every k MD steps (impulse multiple time stepping): k = 2: 1.4e-4, 3.0e-4, 1.3e-3;
///   k = 4: 6.5e-4, 1.5e-3, 6.5e-3. The ratio is 4.6, 5.0, 5.0, impulse MTS's (k² − 1) law
///   (5): a second-order error in the slow step, so no k > 1 is MD to the 1e-6, for
///   which (k² − 1) Δt² would have to be a thousandth of Δt² (the 2-D coupled run refuses
///   multi-rate T: LAMMPS computes every atom's force at every MD step anyway, so it would save
///   nothing). Asserted: k = 4 over k = 2 in 4–6, both above 1e-5.
#[test]
fn a_free_2d_mmmd_block_moves_as_the_atoms_would() {
    let worst = |atomwise: bool, steps: [i64; 3], dt: f64| -> Vec<f64> {
        let stops: Vec<u64> = [0.25, 0.5, 1.0].iter().map(|t| (t / dt).round() as u64).collect();
        let md = block_run(false, true, [1; 3], dt, &stops);
        let mmmd = block_run(true, atomwise, steps, dt, &stops);
        md.iter()
            .zip(&mmmd)
            .map(|(a, b)| {
                let umax = a.iter().fold(0.0f64, |m, u| m.max(u[0].hypot(u[1])));
                a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x[0] - y[0]).hypot(x[1] - y[1]))) / umax
            })
            .collect()
    };
    let show = |what: &str, e: &[f64]| {
        eprintln!("{what}: max |u − u_MD| / max |u| at 0.25, 0.5, 1 ps = {:?}", e.iter().map(|v| format!("{v:.3e}")).collect::<Vec<_>>())
    };
    let lammps = worst(true, [1; 3], 0.001);
    show("atom by atom", &lammps);
    assert!(lammps.iter().all(|&e| e == 0.0), "atom by atom through LAMMPS is MD itself");
    let (own, half) = (worst(false, [1; 3], 0.001), worst(false, [1; 3], 0.0005));
    show("own variables, 1 fs", &own);
    show("own variables, 0.5 fs", &half);
    for (e, h) in own.iter().zip(&half) {
        assert!(*e < 1e-6, "own variables: {e:e}");
        assert!((3.6..4.4).contains(&(e / h)), "halving Δt divided the difference by {} (second order: 4)", e / h);
    }
    let (multi2, multi4) = (worst(false, [1, 2, 2], 0.001), worst(false, [1, 4, 4], 0.001));
    show("φ and S every 2 MD steps", &multi2);
    show("φ and S every 4 MD steps", &multi4);
    for (e2, e4) in multi2.iter().zip(&multi4) {
        let ratio = e4 / e2;
        assert!(*e2 > 1e-5 && (4.0..6.0).contains(&ratio), "multi-rate: k = 2 {e2:e}, k = 4 {e4:e}, ratio {ratio} ((k² − 1): 5)");
    }
}

/// (g) `output.dump_every` in a coupled run: one LAMMPS text dump per frame of A ∪ T's atoms
/// (id, type, region 1 = A / 2 = T, x, v) and of M's points (x, u, mass), read back with the
/// format's parser: every frame has every atom once, the step-0 atoms sit at their initial
/// positions (reference + Eq. 33's displacement, to the 11 digits written), A's region count is the scene's
/// 30 × 30, and M's displacements at a profile step are those of `field_<step>_macro.csv`. A
/// `dump_every` that is not a whole number of macro steps is refused, naming the field.
#[test]
fn a_coupled_run_dumps_atoms_and_points_for_ovito() {
    use peribridge::output::dump::read;
    let text = small_text()
        .replace("duration = 2.0", "duration = 0.4")
        .replace("profiles = [0, 125, 250]", "profiles = [0, 25, 50]")
        .replace("\n[output]", "\n[output]\ndump_every = 80");
    let scene = tmp("dump.toml");
    std::fs::write(&scene, &text).unwrap();
    let out = tmp("dump-run");
    let o = bin().args(["run", "--quiet", scene.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = Scene::parse(&text).unwrap();
    let g = s.geometry();
    let (u0, _) = peribridge::initial::initial_state(&s, &g);
    let lammps_atoms = g.sites.iter().filter(|x| x.region != Region::Macro).count();
    let m_points = g.cell_regions.iter().filter(|&&r| r == Region::Macro).count();
    for step in (0..=400).step_by(80) {
        let d = read(&out.join(format!("dump_atoms.{step}.lammpstrj"))).unwrap();
        let (t, cols, rows) = (d.timestep, d.columns, d.rows);
        assert_eq!((t, cols.join(" ").as_str(), d.elements), (step, "id type region x y z vx vy vz", None));
        assert_eq!(rows.len(), lammps_atoms, "step {step}: atoms");
        let mut ids: Vec<i64> = rows.iter().map(|r| r[0] as i64).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), lammps_atoms, "step {step}: every atom once");
        assert_eq!(rows.iter().filter(|r| r[2] == 1.0).count(), 900, "A's atoms");
        let d = read(&out.join(format!("dump_macro.{step}.lammpstrj"))).unwrap();
        let (t, cols, points) = (d.timestep, d.columns, d.rows);
        assert_eq!((t, cols.join(" ").as_str(), points.len()), (step, "id type x y z ux uy uz mass", m_points));
    }
    // Step 0: the atoms where the initial state put them. LAMMPS's ids follow the scene's
    // sites of A ∪ T in order.
    let rows = read(&out.join("dump_atoms.0.lammpstrj")).unwrap().rows;
    let sites: Vec<usize> = (0..g.sites.len()).filter(|&i| g.sites[i].region != Region::Macro).collect();
    let worst = rows
        .iter()
        .map(|r| {
            let i = sites[r[0] as usize - 1];
            (0..2).map(|d| (r[3 + d] - g.sites[i].x[d] - u0[i][d]).abs()).fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    // Written to 11 significant digits: 1e-10 of coordinates up to 1,400 Å.
    assert!(worst < 2e-7, "step 0: atoms {worst} Å from their initial positions");
    // M at macro step 50 (MD step 400): the dump's u against the field file's.
    let points = read(&out.join("dump_macro.400.lammpstrj")).unwrap().rows;
    let field = std::fs::read_to_string(out.join("field_50_macro.csv")).unwrap();
    let rows: Vec<Vec<f64>> = field.lines().skip(1).map(|l| l.split(',').map(|v| v.trim().parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), points.len());
    for (p, f) in points.iter().zip(&rows) {
        assert!((p[5] - f[2]).abs() < 1e-12 && (p[6] - f[3]).abs() < 1e-12, "u {:?} against the field's {:?}", &p[5..7], &f[2..4]);
        assert!((p[2] - p[5] - f[0]).abs() < 2e-7 && (p[3] - p[6] - f[1]).abs() < 2e-7, "X + u against the field's X");
    }
    // The dump steps are stops of the run, so that a checkpoint taken at one (SIGINT there)
    // is a valid place to resume (the outside tester found such a run refused on --resume).
    let every8 = Scene::parse(&text.replace("dump_every = 80", "dump_every = 8")).unwrap();
    assert!([8, 16, 24, 392].iter().all(|k| every8.stops().contains(k)), "dump steps are stops");
    let bad = tmp("dump-bad.toml");
    std::fs::write(&bad, text.replace("dump_every = 80", "dump_every = 5")).unwrap();
    let o = bin().args(["run", bad.to_str().unwrap(), "--out", tmp("dump-bad-run").to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("`output.dump_every`") && err.contains("multiple of the 8 MD steps"), "{err}");
}
