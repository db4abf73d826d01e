//! The user's own reference structure (`lattice.read_data`): wave1d-eam's relaxed chain, as
//! `peribridge export` wrote it (lammps_inputs/wave1d-eam/reference.data), read back instead of
//! `lattice.relax = true` gives the same baseline and coupled run to the last bit (the file
//! holds the positions in shortest round-trip form, which LAMMPS reads exactly); structures that
//! are not one atom per site of the scene's type are refused, naming the field and the atom.

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");
const DATA: &str = "lammps_inputs/wave1d-eam/reference.data";

/// wave1d-eam with `lattice.read_data = data` in place of `relax = true`.
fn scene(tmp: &Path, data: &str) -> PathBuf {
    let text = std::fs::read_to_string("configs/wave1d-eam.toml").unwrap();
    let relax = text.lines().find(|l| l.starts_with("relax = true")).unwrap();
    let path = tmp.join("own.toml");
    std::fs::write(&path, text.replace(relax, &format!("read_data = {data:?}"))).unwrap();
    path
}

fn run(mode: &str, scene: &Path, out: &Path) -> std::process::Output {
    Command::new(BIN).args([mode, scene.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()]).output().unwrap()
}

#[test]
fn a_structure_read_from_a_data_file_is_the_reference_relax_would_make() {
    let tmp = tempfile::tempdir().unwrap();
    let own = scene(tmp.path(), DATA);
    for mode in ["baseline", "run"] {
        let (mine, theirs) = (tmp.path().join(format!("own-{mode}")), tmp.path().join(format!("relax-{mode}")));
        let o = run(mode, &own, &mine);
        assert!(o.status.success(), "{mode}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(run(mode, Path::new("configs/wave1d-eam.toml"), &theirs).status.success());
        let read = |d: &Path| std::fs::read(d.join("energy.csv")).unwrap();
        assert!(read(&mine) == read(&theirs), "{mode}: energy.csv differs from lattice.relax's");
    }
}

/// Hostile structures: each refused with exit 2 naming `lattice.read_data` and what is wrong,
/// nothing left behind.
#[test]
fn a_structure_off_the_scenes_sites_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(DATA).unwrap();
    let atom = |id: usize| text.lines().find(|l| l.starts_with(&format!("{id} 1 "))).unwrap().to_string();
    let shifted = {
        let line = atom(100);
        let w: Vec<&str> = line.split_whitespace().collect();
        format!("100 1 {} 0.0 0.0", w[2].parse::<f64>().unwrap() + 1.0)
    };
    let cases: Vec<(&str, String, &str)> = vec![
        // A vacancy in A is taken (tests/defects.rs), but LAMMPS's gather needs the ids whole.
        ("id_gap", text.replace(&format!("{}\n", atom(7)), "").replace("1250 atoms", "1249 atoms"), "needs atom ids 1 to 1249"),
        ("extra_atom", text.replace("1250 atoms", "1251 atoms") + "1251 1 1.0 0.0 0.0\n", "interstitials are not supported"),
        ("shifted", text.replace(&atom(100), &shifted), "atom 100"),
        (
            "type",
            text.replace("1 atom types", "2 atom types").replace(&atom(5), &atom(5).replacen("5 1 ", "5 2 ", 1)),
            "declares 2 atom types",
        ),
        ("garbage", "this is not a data file\n".to_string(), "no LAMMPS data file header"),
        ("unreadable", "title\n\n1250 atoms\n1 atom types\n\nAtoms\n\n1 1 x y z\n".to_string(), "is not read by LAMMPS"),
        // LAMMPS allocates for a header's counts before it reads a line: 10⁹ atoms took 23 GB.
        ("huge", text.replace("1250 atoms", "1000000000 atoms"), "holds 1000000000 atoms"),
        ("bonds", text.replace("1 atom types", "1 atom types\n5 bonds"), "declares 5 bonds"),
        // Read whole, a file padded far beyond its atoms costs its size in memory.
        ("padded", format!("{text}\n{}\n", " ".repeat(3 << 20)), "more than a structure of the scene's 1250 sites"),
        ("nul_tail", format!("{text}{}", "\0".repeat(10000)), "NUL byte"),
    ];
    for (name, data, says) in cases {
        let file = tmp.path().join(format!("{name}.data"));
        std::fs::write(&file, data).unwrap();
        let own = scene(tmp.path(), file.to_str().unwrap());
        for mode in ["baseline", "run"] {
            let out = tmp.path().join(format!("{name}-{mode}"));
            let o = run(mode, &own, &out);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{name} {mode}: {err}");
            assert!(err.contains("lattice.read_data") && err.contains(says), "{name} {mode}: {err}");
            assert!(!out.exists(), "{name} {mode}: {} left", out.display());
        }
    }
    // At load: a missing file, and read_data with relax (two references).
    let own = scene(tmp.path(), "no/such.data");
    let o = Command::new(BIN).arg("check").arg(&own).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is refused as a LAMMPS data file: not found"));
    let text = std::fs::read_to_string(scene(tmp.path(), DATA)).unwrap().replace("[lattice]", "[lattice]\nrelax = true");
    std::fs::write(tmp.path().join("both.toml"), text).unwrap();
    let o = Command::new(BIN).arg("check").arg(tmp.path().join("both.toml")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("both make the reference"));
}

/// A structure edited after the scene was read (a resumed run, whose stored scene keeps the
/// file's digest) is refused, naming the field.
#[test]
fn a_structure_changed_since_the_scene_was_read_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("ref.data");
    std::fs::copy(DATA, &data).unwrap();
    let scene = peribridge::scene::Scene::load(&scene(tmp.path(), data.to_str().unwrap())).unwrap();
    assert!(scene.lattice.read_data_digest.is_some());
    assert!(peribridge::md::reference_geometry(&scene).is_ok());
    // Any edit counts, even one that leaves the positions alone.
    std::fs::write(&data, std::fs::read_to_string(DATA).unwrap() + "\n").unwrap();
    let e = peribridge::md::reference_geometry(&scene).unwrap_err().to_string();
    assert!(e.contains("lattice.read_data") && e.contains("has changed"), "{e}");
}

/// A structure that moves one of T's atoms off its balance is refused by the coupled run naming
/// `lattice.read_data` (the reference-force check blamed the potential before); a Velocities
/// section is said to be unused.
#[test]
fn a_structure_that_loads_t_is_refused_naming_it_and_unused_velocities_are_said() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(DATA).unwrap();
    let line = text.lines().find(|l| l.starts_with("600 1 ")).unwrap().to_string();
    let x: f64 = line.split_whitespace().nth(2).unwrap().parse().unwrap();
    let file = tmp.path().join("t.data");
    std::fs::write(&file, text.replace(&line, &format!("600 1 {:?} 0.0 0.0", x + 0.05))).unwrap();
    let out = tmp.path().join("t-run");
    let o = run("run", &scene(tmp.path(), file.to_str().unwrap()), &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("`lattice.read_data`") && err.contains("T's atom"), "{err}");
    assert!(!out.exists());
    let velocities: String = (1..=1250).map(|i| format!("{i} 5.0 0.0 0.0\n")).collect();
    let file = tmp.path().join("v.data");
    std::fs::write(&file, format!("{text}\nVelocities\n\n{velocities}")).unwrap();
    let o = run("baseline", &scene(tmp.path(), file.to_str().unwrap()), &tmp.path().join("v-base"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("Velocities section, which is not used"), "{err}");
}
