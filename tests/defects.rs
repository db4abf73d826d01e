//! Defects in A (`[defects]`): every kind builds and runs in the baseline and the coupled run
//! as LAMMPS itself holds it (its own dump, read back here against sites this file computes),
//! what would reach T is refused, a void at rest stays at rest, and defected wave2d-small runs
//! follow their pure-MD baselines as the perfect one does (tests/coupled2d.rs).

use std::path::{Path, PathBuf};
use std::process::Command;

use peribridge::run::coupled::Coupled;
use peribridge::scene::Scene;

const A0: f64 = 2.878;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("peribridge-defects-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_peribridge"))
}

fn edited(config: &str, edits: &[(&str, &str)]) -> String {
    let mut text = std::fs::read_to_string(config).unwrap();
    for (old, new) in edits {
        assert!(text.contains(old), "{old}");
        text = text.replacen(old, new, 1);
    }
    text
}

/// wave2d-small with `defects` (a `[defects]` table's body) and LAMMPS's own dump of group
/// `atomistic` at step 0 (`own.lammpstrj`).
fn small_with(defects: &str) -> String {
    let text = edited("configs/wave2d-small.toml", &[("name = \"wave2d-small\"", "name = \"defected\"")]);
    format!("{text}\n[defects]\n{defects}\n\n[lammps]\ncommands = [\"dump own atomistic custom 2000 own.lammpstrj id x y z\"]\n")
}

/// The sites of wave2d-small's A, computed here from the scene's layout (docs/design.md
/// section 4: the 72 × 72 rectangle's centre 30 rows of 30 atoms, atom i of row j at
/// x = (i + (j mod 2)/2) a0, y = j (√3/2) a0).
fn small_a_sites() -> Vec<[f64; 3]> {
    (21..51).flat_map(|j| (21..51).map(move |i| [(i as f64 + (j % 2) as f64 / 2.0) * A0, j as f64 * 0.75f64.sqrt() * A0, 0.0])).collect()
}

/// The positions of the first frame of a LAMMPS text dump `id x y z`, after LAMMPS's own
/// "NUMBER OF ATOMS" count (checked against the rows).
fn first_frame(path: &Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let lines: Vec<&str> = text.lines().collect();
    let count_at = lines.iter().position(|l| l.starts_with("ITEM: NUMBER OF ATOMS")).unwrap();
    let n: usize = lines[count_at + 1].trim().parse().unwrap();
    let rows = lines.iter().position(|l| l.starts_with("ITEM: ATOMS")).unwrap() + 1;
    let x: Vec<[f64; 3]> = lines[rows..rows + n]
        .iter()
        .map(|l| {
            let w: Vec<f64> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
            [w[1], w[2], w[3]]
        })
        .collect();
    assert!(lines.get(rows + n).is_none_or(|l| l.starts_with("ITEM:")), "more rows than LAMMPS's count {n}");
    x
}

/// Asserts that `atoms` (LAMMPS's) are `sites` less exactly `removed`: each atom within 0.05 Å
/// of a site (the pulse moves none by more than its 0.0108 Å peak), every site kept holding one.
fn holds_all_but(atoms: &[[f64; 3]], sites: &[[f64; 3]], removed: &Removed, what: &str) {
    let expected: Vec<&[f64; 3]> = sites.iter().filter(|s| !removed(s)).collect();
    assert_eq!(atoms.len(), expected.len(), "{what}: LAMMPS holds {} atoms in A, expected {}", atoms.len(), expected.len());
    let mut held = vec![false; expected.len()];
    for x in atoms {
        let k = expected.iter().position(|s| (0..3).all(|d| (s[d] - x[d]).abs() < 0.05));
        let k = k.unwrap_or_else(|| panic!("{what}: LAMMPS has an atom at {x:?}, on no kept site"));
        assert!(!held[k], "{what}: two atoms on {:?}", expected[k]);
        held[k] = true;
    }
}

/// Which of A's sites a defect removes.
type Removed = dyn Fn(&[f64; 3]) -> bool;

fn run_modes(text: &str, name: &str) -> [PathBuf; 2] {
    let scene = tmp(&format!("{name}.toml"));
    std::fs::write(&scene, text).unwrap();
    ["baseline", "run"].map(|mode| {
        let out = tmp(&format!("{name}-{mode}"));
        let o = bin().args([mode, "--quiet", scene.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{name} {mode}: {}", String::from_utf8_lossy(&o.stderr));
        out
    })
}

/// Vacancies, a void and a slit in wave2d-small, and a vacancy in wave1d's chain: the baseline
/// and the coupled run each hold, by LAMMPS's own dump of A, exactly A's sites less the
/// removed ones (2, the 19 within 6 Å of the centre site, the 9 of its row within 12 Å; in
/// the chain site 100), and both run to the end.
#[test]
fn every_defect_kind_builds_and_runs_as_lammps_holds_it() {
    let c = [36.0 * A0, 36.0 * 0.75f64.sqrt() * A0];
    let near = |s: &[f64; 3], p: [f64; 2], r: f64| (s[0] - p[0]).hypot(s[1] - p[1]) <= r;
    let vacancies = [[80.58, 89.73], [110.8, 97.2]];
    let kinds: [(&str, String, Box<Removed>, usize); 3] = [
        ("vacancies", format!("vacancies = {vacancies:?}"), Box::new(move |s| vacancies.iter().any(|&p| near(s, p, 0.1))), 2),
        ("void", format!("voids = [{{ center = {c:?}, radius = 6.0 }}]"), Box::new(move |s| near(s, c, 6.0)), 19),
        (
            "slit",
            format!("slits = [{{ center = {c:?}, half_length = 12.0, angle = 0 }}]"),
            Box::new(move |s| (s[1] - c[1]).abs() < 0.1 && (s[0] - c[0]).abs() <= 12.0),
            9,
        ),
    ];
    let sites = small_a_sites();
    for (name, body, removed, count) in &kinds {
        assert_eq!(sites.iter().filter(|s| removed(s)).count(), *count, "{name}");
        for dir in run_modes(&small_with(body), name) {
            holds_all_but(&first_frame(&dir.join("own.lammpstrj")), &sites, removed, &format!("{name} in {}", dir.display()));
            assert!(dir.join("summary.json").is_file());
        }
    }
    let chain = edited(
        "configs/wave1d.toml",
        &[("duration = 50.0", "duration = 0.96"), ("profiles = [2250, 5000]", "profiles = [0]"), ("residual_times = [30.0, 50.0]", "")],
    )
        + "\n[defects]\nvacancies = [[287.9]]\n\n[lammps]\ncommands = [\"dump own atomistic custom 960 own.lammpstrj id x y z\"]\n";
    let chain_sites: Vec<[f64; 3]> = (0..475).map(|i| [i as f64 * A0, 0.0, 0.0]).collect();
    for dir in run_modes(&chain, "chain") {
        let atoms = first_frame(&dir.join("own.lammpstrj"));
        holds_all_but(&atoms, &chain_sites, &|s| (s[0] - 100.0 * A0).abs() < 0.1, "chain vacancy");
    }
}

/// A defect that reaches T (or lies in it) is refused by `check` and `run` alike, exit 2,
/// naming the key and the distance from T (the corpus in tests/bad_scenes/ has the messages
/// word for word).
#[test]
fn a_defect_that_would_enter_t_is_refused_by_check_and_run() {
    // A's rows are 21 to 50 (y = 52.34 to 124.62 Å), T's 15 to 20 and 51 to 56: the void at row
    // 24 reaches row 22, two rows (4.98 Å) from T; the slit runs into T at both ends; the
    // vacancy is on row 19.
    for (body, key, says) in [
        ("voids = [{ center = [103.608, 59.818], radius = 6.0 }]", "defects.voids[0]", "4.985 Å from T's atom at"),
        ("slits = [{ center = [103.608, 89.726], half_length = 60.0, angle = 0 }]", "defects.slits[0]", "which is in T"),
        ("vacancies = [[105.047, 47.355]]", "defects.vacancies[0]", "which is in T"),
    ] {
        let scene = tmp("refused.toml");
        std::fs::write(&scene, small_with(body)).unwrap();
        for mode in ["check", "run"] {
            let out = tmp("refused-run");
            let mut cmd = bin();
            cmd.args([mode, scene.to_str().unwrap()]);
            if mode == "run" {
                cmd.args(["--out", out.to_str().unwrap()]);
            }
            let o = cmd.output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{mode} {key}: {err}");
            assert!(err.contains(&format!("`{key}`")) && err.contains(says), "{mode} {key}: {err}");
            assert!(!out.exists(), "{mode} wrote {}", out.display());
        }
    }
}

/// A void at rest (no displacement, no velocity) stays at rest over 400 MD steps (50 macro
/// steps), coupled and in pure MD: every region's energy above the defected reference is 0 to
/// round-off (bound 1e-12 eV; LAMMPS's per-atom energies of −0.29 eV summed over 5165 atoms
/// round at ~1e-13), and LAMMPS puts no force on any atom of the reference (bound 1e-12 eV/Å:
/// with this nearest-neighbour Morse every remaining bond is at r0). Measured above the
/// perfect lattice's reference instead, E_A would be the void rim's 30 cut bonds, 30 D/2 = 1.45 eV.
#[test]
fn a_void_at_rest_stays_at_rest() {
    let scene = Scene::load(Path::new("configs/wave2d-void.toml")).unwrap();
    let g = peribridge::md::reference_geometry(&scene).unwrap();
    let zero = vec![[0.0; 3]; g.sites.len()];
    let mut c = Coupled::new(&scene, g.clone(), &zero, &zero, false).unwrap();
    c.lammps(|l| l.command("run 0 post no")).unwrap().unwrap();
    c.run_guarded(0, 400).unwrap();
    let e = c.energies(0.4).unwrap();
    eprintln!("coupled at rest after 0.4 ps: E_A, E_T, E_M = {:?} eV", e.regions);
    assert!(e.regions.iter().all(|v| v.abs() <= 1e-12), "{:?}", e.regions);

    let mut lmp = peribridge::md::open_checked(&scene, &g).unwrap();
    lmp.command("run 0 post no").unwrap();
    let pe_ref = lmp.gather("c_pe_atom", 1).unwrap();
    let f = lmp.gather("f", 3).unwrap();
    assert!(f.iter().all(|v| v.abs() <= 1e-12), "largest force {:e}", f.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    lmp.command("fix integrate all nve").unwrap();
    lmp.command("run 400 pre no post no").unwrap();
    let (pe, ke) = (lmp.gather("c_pe_atom", 1).unwrap(), lmp.gather("c_ke_atom", 1).unwrap());
    let (e, _) = peribridge::diagnostics::region_energies(&g, &ke, &pe, &pe_ref);
    eprintln!("pure MD at rest after 0.4 ps: E_A, E_T, E_M = {e:?} eV");
    assert!(e.iter().all(|v| v.abs() <= 1e-12), "{e:?}");
}

/// wave2d-small resolved as in tests/coupled2d.rs (A 60 × 60, 60 × 60 cells, σ = 40 Å) with a
/// defect at the centre site of A (row 90, atom 90).
fn resolved_with(defects: &str) -> String {
    edited(
        "configs/wave2d-small.toml",
        &[
            ("atomistic = [30, 30]", "atomistic = [60, 60]"),
            ("macro_points = [24, 24]", "macro_points = [60, 60]"),
            ("sigma = 16.0", "sigma = 40.0"),
            ("modulation = 0.08", "modulation = 0.0"),
            ("wavelength = 8.0", "wavelength = 20.0"),
            ("cutoff = 48.0", "cutoff = 120.0"),
            ("duration = 2.0", "duration = 2.4"),
            ("profiles = [0, 125, 250]", "profiles = [0, 100, 150, 300]\nresidual_times = [1.2, 2.4]"),
        ],
    ) + &format!("\n[defects]\n{defects}\n")
}

fn metrics(dir: &Path) -> serde_json::Value {
    serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()["metrics"].clone()
}

/// A void of radius 6 Å (two spacings, 19 sites) and, separately, a slit (9 atoms of a row)
/// at the centre of the resolved wave2d-small, the coupled run against the pure-MD baseline of
/// the same defected domain, with the perfect scene's bounds (tests/coupled2d.rs): e_M below
/// 3 % at 100 and 150 Δt_m, while the pulse's ring is in A ∪ T, and below the 8 % guard at
/// 300 Δt_m, when it has crossed into M and met the free edge; E_A/E0 within 1e-2 of pure MD's
/// at 1.2 and 2.4 ps (the absorber test's bound on T's 2 cells). Measured: void e_M 0.66 %,
/// 1.03 %, 1.07 %, E_A/E0 0.6734 against 0.6728 (1.2 ps) and 0.0321 against 0.0327 (2.4 ps);
/// slit e_M 0.66 %, 1.05 %, 2.91 %, E_A/E0 0.7842 against 0.7836 and 0.2342 against 0.2313
/// (the perfect scene: 0.66 %, 1.13 %, 4.74 %; 0.0995 against 0.0955 at 2.4 ps).
#[test]
fn defected_coupled_runs_follow_their_pure_md_baselines() {
    let centre = "[259.02, 224.318]";
    for (name, body) in [
        ("void", format!("voids = [{{ center = {centre}, radius = 6.0 }}]")),
        ("slit", format!("slits = [{{ center = {centre}, half_length = 12.0, angle = 0 }}]")),
    ] {
        let [base, run] = run_modes(&resolved_with(&body), &format!("resolved-{name}"));
        let o = bin().args(["compare", run.to_str().unwrap(), base.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (mr, mb) = (metrics(&run), metrics(&base));
        eprintln!("{name}: e_M {}; E_A/E0 coupled {}, pure MD {}", mr["macro_error"], mr["residual_energy_at"], mb["residual_energy_at"]);
        for (step, bound) in [("100", 0.03), ("150", 0.03), ("300", 0.08)] {
            let v = mr["macro_error"][step].as_f64().unwrap();
            assert!(v < bound, "{name}: e_M at {step} Δt_m = {v} (bound {bound})");
        }
        for t in ["1.2", "2.4"] {
            let excess = mr["residual_energy_at"][t].as_f64().unwrap() - mb["residual_energy_at"][t].as_f64().unwrap();
            assert!(excess.abs() <= 1e-2, "{name}: E_A/E0 at {t} ps {excess:e} above pure MD");
        }
    }
}

/// wave2d-small's reference structure (`lammps_inputs/wave2d-small/reference.data`) without the
/// atoms at `gone` (within 0.1 Å), ids renumbered from 1, written to `path`.
fn structure_without(path: &Path, gone: &[[f64; 2]]) {
    let text = std::fs::read_to_string("lammps_inputs/wave2d-small/reference.data").unwrap();
    let (head, atoms) = text.split_once("Atoms # atomic\n\n").unwrap();
    let kept: Vec<Vec<&str>> = atoms
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .filter(|w| {
            let x: Vec<f64> = w[2..4].iter().map(|v| v.parse().unwrap()).collect();
            !gone.iter().any(|g| (x[0] - g[0]).hypot(x[1] - g[1]) < 0.1)
        })
        .collect();
    assert_eq!(kept.len(), 5184 - gone.len());
    let rows: Vec<String> = kept.iter().enumerate().map(|(k, w)| format!("{} {}", k + 1, w[1..].join(" "))).collect();
    let head = head.replace("5184 atoms", &format!("{} atoms", kept.len()));
    std::fs::write(path, format!("{head}Atoms # atomic\n\n{}\n", rows.join("\n"))).unwrap();
}

/// `lattice.read_data` of a structure with vacancies: the void's 19 sites missing from
/// wave2d-small's structure make the same defected A as `[defects]` does (the baseline's E(0)
/// and E_A/E0 equal to 1e-12, the same region counts), and a structure missing an atom of T is
/// refused naming the file, the site and its distance from T.
#[test]
fn a_structure_with_vacancies_is_the_same_defected_a() {
    let c = [36.0 * A0, 36.0 * 0.75f64.sqrt() * A0];
    let void: Vec<[f64; 2]> = small_a_sites().iter().filter(|s| (s[0] - c[0]).hypot(s[1] - c[1]) <= 6.0).map(|s| [s[0], s[1]]).collect();
    let file = tmp("void.data");
    structure_without(&file, &void);
    let small = edited("configs/wave2d-small.toml", &[("a0 = 2.878", &format!("a0 = 2.878\nread_data = {:?}", file.to_str().unwrap()))]);
    let scene = tmp("read-void.toml");
    std::fs::write(&scene, &small).unwrap();
    let summaries = [(scene.as_path(), "read"), (Path::new("configs/wave2d-void.toml"), "void")].map(|(s, name)| {
        let out = tmp(&format!("read-{name}"));
        let o = bin().args(["baseline", "--quiet", s.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
    });
    assert_eq!(summaries[0]["regions"], summaries[1]["regions"]);
    assert_eq!(summaries[0]["regions"]["atomistic_atoms"], 881);
    for key in ["initial_energy_ev", "residual_energy"] {
        let [a, b] = summaries.each_ref().map(|s| s["metrics"][key].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-12 * a.abs(), "{key}: {a} from the structure, {b} from [defects]");
    }
    structure_without(&file, &[[36.0 * A0, 20.0 * 0.75f64.sqrt() * A0]]);
    let o = bin().args(["check", scene.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("`lattice.read_data`") || err.contains("lattice.read_data:"), "{err}");
    assert!(err.contains("has no atom on the site at [103.608, 49.848] Å, which is in T"), "{err}");
}
