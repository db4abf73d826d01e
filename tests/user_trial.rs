//! What a LAMMPS user's trial of the command line tripped on: a spacing written one way and
//! refused in the other's terms, a lattice a few digits off its equilibrium refused without
//! saying which digits, `--quiet` that printed the summary, and a negative residual on a
//! many-body potential with nothing to read instead.

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

fn peribridge(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).current_dir(dir).args(args).env("CARGO_MANIFEST_DIR", env!("CARGO_MANIFEST_DIR")).output().unwrap()
}

fn config(name: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(name)).unwrap()
}

/// `old` replaced by `new` in `text`, which must hold it.
fn with(text: &str, old: &str, new: &str) -> String {
    assert!(text.contains(old), "{old:?} not in the scene");
    text.replacen(old, new, 1)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// fcc's cube edge given as `lattice.constant` is refused in the key the scene used, with the
/// potential's equilibrium in that key: not in terms of an `a0` the user never wrote.
#[test]
fn a_spacing_given_as_constant_is_refused_as_constant() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = with(&config("ni3al-l12.toml"), "a0 = 2.522711790773923", "constant = 4.40");
    std::fs::write(tmp.path().join("scene.toml"), scene).unwrap();
    let out = peribridge(tmp.path(), &["check", "scene.toml"]);
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("lattice.constant = 4.4 Å"), "{e}");
    // LAMMPS's zero-pressure L1₂ cube edge (box/relax), the scene's own comment: 3.567653228 Å.
    assert!(e.contains("lattice.constant = 3.56765"), "{e}");
    assert!(!e.contains("lattice.a0 ="), "{e}");
}

/// A Lennard-Jones chain written to four digits of its equilibrium 2^(1/6) σ is refused naming
/// `lattice.a0`, how far off it is and the equilibrium to the digits the join needs; the value
/// the message gives runs.
#[test]
fn a_lattice_off_its_equilibrium_is_refused_with_the_digits_it_needs() {
    let tmp = tempfile::tempdir().unwrap();
    let base = config("wave1d.toml");
    let base = with(&base, "pair_style = \"morse 4.317\"", "pair_style = \"lj/cut 5.0\"");
    let base = with(&base, "pair_coeff = [\"* * 0.0965 2.71 2.878\"]", "pair_coeff = [\"* * 0.0104 3.4\"]");
    let base = with(
        &base,
        "analytic = { kind = \"morse\", d = 0.0965, a = 2.71, r0 = 2.878, cutoff = 4.317 }",
        "analytic = { kind = \"lennard_jones\", epsilon = 0.0104, sigma = 3.4, cutoff = 5.0 }",
    );
    let base = with(&base, "duration = 50.0", "duration = 0.06");
    let base = with(&base, "profiles = [2250, 5000]", "profiles = [0]");
    let base = with(&base, "residual_times = [30.0, 50.0]", "residual_times = [0.06]");
    let scene = |a0: &str| with(&base, "a0 = 2.878", &format!("a0 = {a0}"));
    std::fs::write(tmp.path().join("scene.toml"), scene("3.816")).unwrap();
    let out = peribridge(tmp.path(), &["run", "scene.toml", "--quiet", "--out", "off"]);
    let e = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("`lattice.a0`") && e.contains("9.7e-5 off the potential's equilibrium"), "{e}");
    let given = e.split("lattice.a0 = ").last().unwrap().split(' ').next().unwrap().to_string();
    let exact = 2f64.powf(1.0 / 6.0) * 3.4;
    // LAMMPS's equilibrium, bisected to 1e-12 in the stretch, against the analytic minimum.
    assert!((given.parse::<f64>().unwrap() / exact - 1.0).abs() < 1e-11, "{given} against {exact}");
    assert!(!std::path::Path::new(&tmp.path().join("off")).exists());
    std::fs::write(tmp.path().join("scene.toml"), scene(&given)).unwrap();
    let out = peribridge(tmp.path(), &["run", "scene.toml", "--quiet", "--out", "at"]);
    assert!(out.status.success(), "a0 = {given}: {}", stderr(&out));
}

/// `--quiet` prints nothing on standard output (no summary); the run directory is complete.
/// On the Ni₃Al EAM, whose per-atom energies have terms linear in the displacements, ε_res is
/// negative; KE_A, the column and `residual_kinetic_energy` beside it, is LAMMPS's own `compute
/// ke` of A (written by a user fix, to its 6 printed digits).
#[test]
fn quiet_prints_nothing_and_ke_a_is_lammps_own() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = config("ni3al-l12.toml")
        + "\n[lammps]\ncommands = [\"compute kea atomistic ke\", \"fix kea all ave/time 50 1 50 c_kea file kea.txt\"]\n";
    std::fs::write(tmp.path().join("scene.toml"), scene).unwrap();
    let out = peribridge(tmp.path(), &["baseline", "scene.toml", "--quiet", "--out", "r"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(out.stdout.is_empty(), "--quiet printed {:?}", String::from_utf8_lossy(&out.stdout));
    let dir = tmp.path().join("r");
    let (header, rows) = peribridge::output::read_csv(&dir.join("energy.csv")).unwrap();
    assert_eq!(header.last().map(String::as_str), Some("KE_atomistic_eV"));
    let lammps: Vec<(f64, f64)> = std::fs::read_to_string(dir.join("kea.txt"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let w: Vec<f64> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
            (w[0] * 0.001, w[1])
        })
        .collect();
    assert_eq!(lammps.len(), rows.len());
    let scale = rows.iter().map(|r| r[5]).fold(0.0, f64::max);
    assert!(scale > 0.0);
    for ((t, ke), r) in lammps.iter().zip(&rows) {
        assert!((t - r[0]).abs() < 1e-9 && (ke - r[5]).abs() <= 1e-5 * scale, "t = {t}: LAMMPS {ke}, energy.csv {}", r[5]);
    }
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let m = &summary["metrics"];
    let e0 = rows[0][4];
    assert!(m["residual_energy"].as_f64().unwrap() < 0.0, "{m}");
    let kinetic = m["residual_kinetic_energy"].as_f64().unwrap();
    assert!((kinetic - 2.0 * rows.last().unwrap()[5] / e0).abs() < 1e-12 * kinetic.abs(), "{kinetic}");
    assert!(kinetic > 0.0);
}

/// A 2-D coupled scene whose `read_data` structure moves an atom of A off its site (a defect
/// in A) runs: the seam is built on the lattice's sites, not on the structure's positions (it
/// was refused as "the seam between T and M cannot be built"). The same move on an atom of T
/// is refused naming `lattice.read_data`.
#[test]
fn an_atom_off_its_site_in_a_couples_and_in_t_is_refused() {
    use peribridge::scene::{Region, Scene};
    let tmp = tempfile::tempdir().unwrap();
    let scene = with(&config("wave2d-small.toml"), "duration = 2.0", "duration = 0.2");
    let scene = with(&scene, "profiles = [0, 125, 250]", "profiles = [0, 25]");
    std::fs::write(tmp.path().join("base.toml"), &scene).unwrap();
    let out = peribridge(tmp.path(), &["export", "base.toml", "--out", "ex"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let data = std::fs::read_to_string(tmp.path().join("ex/reference.data")).unwrap();
    let geometry = Scene::load(&tmp.path().join("base.toml")).unwrap().geometry();
    let centre = geometry.sites.iter().filter(|s| s.region == Region::Atomistic).fold([0.0; 2], |c, s| [c[0] + s.x[0], c[1] + s.x[1]]);
    let count = geometry.sites.iter().filter(|s| s.region == Region::Atomistic).count() as f64;
    let nearest = |region: Region, to: [f64; 2]| {
        (0..geometry.sites.len())
            .filter(|&i| geometry.sites[i].region == region)
            .min_by(|&a, &b| {
                let d = |i: usize| (geometry.sites[i].x[0] - to[0]).hypot(geometry.sites[i].x[1] - to[1]);
                d(a).total_cmp(&d(b))
            })
            .unwrap()
    };
    let in_a = nearest(Region::Atomistic, [centre[0] / count, centre[1] / count]);
    let in_t = nearest(Region::Transition, [0.0, 0.0]);
    for (name, site, ok) in [("a", in_a, true), ("t", in_t, false)] {
        // The atom's x moved by 0.3 Å (0.10 a0, within read_data's 0.25 a0).
        let moved: String = data
            .lines()
            .map(|l| {
                let w: Vec<&str> = l.split_whitespace().collect();
                if w.len() == 5 && w[0] == (site + 1).to_string() {
                    format!("{} {} {} {} {}\n", w[0], w[1], w[2].parse::<f64>().unwrap() + 0.3, w[3], w[4])
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        assert_ne!(moved, data.clone() + "\n");
        std::fs::write(tmp.path().join(format!("{name}.data")), moved).unwrap();
        let own = with(&scene, "a0 = 2.878", &format!("a0 = 2.878\nread_data = \"{name}.data\""));
        std::fs::write(tmp.path().join(format!("{name}.toml")), own).unwrap();
        // check says what run does: it sets the coupled run up as run would.
        let check = peribridge(tmp.path(), &["check", &format!("{name}.toml")]);
        let said = String::from_utf8_lossy(&check.stdout).into_owned();
        let verdict = if ok { "coupled run: accepted" } else { "coupled run: `peribridge run` refuses it (scene: `lattice.read_data`" };
        assert!(check.status.success() && said.contains(verdict) && said.contains("pure-MD baseline: accepted"), "{said}");
        let out = peribridge(tmp.path(), &["run", &format!("{name}.toml"), "--quiet", "--out", &format!("run-{name}")]);
        if ok {
            assert!(out.status.success(), "an off-site atom in A: {}", stderr(&out));
        } else {
            assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
            assert!(stderr(&out).contains("lattice.read_data") && stderr(&out).contains("T's atom"), "{}", stderr(&out));
        }
    }
    // A vacancy whose atom is deleted without renumbering the others' ids: refused by run and
    // baseline alike, so by check too, with their message (a vacancy with ids 1 to N − 1 is
    // taken: tests/defects.rs).
    let atoms = geometry.sites.len();
    let vacancy: String = data
        .lines()
        .filter(|l| !l.starts_with(&format!("{} 1 ", in_a + 1)))
        .map(|l| l.replace(&format!("{atoms} atoms"), &format!("{} atoms", atoms - 1)) + "\n")
        .collect();
    std::fs::write(tmp.path().join("vacancy.data"), vacancy).unwrap();
    std::fs::write(tmp.path().join("vacancy.toml"), with(&scene, "a0 = 2.878", "a0 = 2.878\nread_data = \"vacancy.data\"")).unwrap();
    for cmd in ["check", "run", "baseline"] {
        let out = peribridge(tmp.path(), &[cmd, "vacancy.toml", "--quiet"][..if cmd == "check" { 2 } else { 3 }]);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {}", stderr(&out));
        assert!(stderr(&out).contains("lattice.read_data") && stderr(&out).contains("needs atom ids 1 to"), "{cmd}: {}", stderr(&out));
    }
}
