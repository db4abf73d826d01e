//! The corpus of bad scene files: each `tests/bad_scenes/NAME.toml` must fail to load with
//! exactly the message in `NAME.err`.

use std::path::Path;

use peribridge::scene::Scene;

#[test]
fn every_bad_scene_gives_its_exact_error() {
    let dir = Path::new("tests/bad_scenes");
    let mut checked = 0;
    let mut failures = Vec::new();
    let mut paths: Vec<_> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "toml")).collect();
    paths.sort();
    for path in paths {
        let expected =
            std::fs::read_to_string(path.with_extension("err")).unwrap_or_else(|_| panic!("{} has no .err file", path.display()));
        match Scene::load(&path) {
            Ok(_) => failures.push(format!("{}: loaded, expected {expected:?}", path.display())),
            Err(e) if e.to_string() == expected.trim_end() => checked += 1,
            Err(e) => failures.push(format!("{}:\n  got      {:?}\n  expected {:?}", path.display(), e.to_string(), expected.trim_end())),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(checked >= 25, "only {checked} bad scenes");
}

#[test]
fn shipped_configs_load() {
    let configs = [
        "configs/wave1d.toml",
        "configs/wave1d-nofilter.toml",
        "configs/wave1d-paperfilter.toml",
        "configs/wave1d-pd.toml",
        "configs/wave1d-eam.toml",
        "configs/material-si-diamond.toml",
        "configs/ni3al-l12.toml",
        "configs/material-fe-bcc.toml",
        "configs/material-coal-b2.toml",
        "configs/wavepacket1d.toml",
        "configs/wavepacket1d-paperfilter.toml",
        "configs/wave2d.toml",
        "configs/wave2d-parallelogram.toml",
        "configs/wave2d-small.toml",
        "configs/wave2d-void.toml",
        "configs/wave2d-load.toml",
        "configs/wave1d-thermostat.toml",
    ];
    for p in configs {
        let s = Scene::load(Path::new(p)).unwrap_or_else(|e| panic!("{p}: {e}"));
        let g = s.geometry();
        match s.name.as_str() {
            // docs/design.md section 4: 475 + 25 atoms, 150 PD points of 5 atoms.
            "wave1d-paperfilter" => {
                assert_eq!(g.region_counts(), [475, 25, 750]);
                assert!((g.sites[474].x[0] - 1364.2).abs() < 0.1 && g.sites[1249].x[0] < 3598.0);
            }
            // The project's layout: the same A and domain end, T lengthened to 40 cells.
            "wave1d" | "wave1d-nofilter" => assert_eq!(g.region_counts(), [475, 200, 575]),
            // The paper's rectangle: 150 × 150 atoms in A, 160 × 160 cells of 9 atoms; T is the
            // 180 × 180 rectangle around A plus the jag of the cells crossing its vertical edges
            // (tests/geometry.rs checks the shape).
            "wave2d" => {
                assert_eq!(g.region_counts()[0], 150 * 150);
                assert!(g.region_counts()[1] >= 180 * 180 - 150 * 150, "{:?}", g.region_counts());
                assert_eq!(g.sites.len(), 480 * 480);
                assert_eq!(g.cells, [160, 160, 1]);
            }
            // The lattice's parallelogram: T exactly 5 cells of 3 atoms thick.
            "wave2d-parallelogram" => {
                assert_eq!(g.region_counts()[0], 150 * 150);
                assert_eq!(g.region_counts()[1], 180 * 180 - 150 * 150);
                assert_eq!(g.cells, [160, 160, 1]);
            }
            // 12 × 12 × 12 primitive bcc cells (tests/crystals.rs reads the block back from LAMMPS).
            "fe-bcc" | "coal-b2" => assert_eq!((g.sites.len(), g.region_counts()[0]), (1728, 64)),
            // The PD body alone fills wave1d's 1250-atom chain.
            "wave1d-pure" => assert_eq!(g.region_counts(), [0, 0, 1250]),
            _ => {}
        }
    }
}

#[test]
fn a_potential_file_lammps_ships_is_found() {
    // The same scene as potential_file_missing.toml with a file of the wheel's potentials.
    let text =
        std::fs::read_to_string("tests/bad_scenes/potential_file_missing.toml").unwrap().replace("NoSuchAl.eam.alloy", "AlCu.eam.alloy");
    Scene::parse(&text).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn a_diamond_scene_is_for_the_material_command_only() {
    // The table relaxes diamond's motif; MD scenes and PD grids are Bravais, so `baseline` and
    // `run` refuse the scene as bad input before writing anything, naming the field.
    let bin = env!("CARGO_BIN_EXE_peribridge");
    let tmp = tempfile::tempdir().unwrap();
    for cmd in ["baseline", "run"] {
        let out = std::process::Command::new(bin)
            .args([cmd, "--quiet", "--out"])
            .arg(tmp.path().join(cmd))
            .arg("configs/material-si-diamond.toml")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("`lattice.kind`: diamond has a two-atom motif"), "{cmd}: {err}");
        assert!(!tmp.path().join(cmd).exists());
    }
    let out = std::process::Command::new(bin).args(["material", "configs/material-si-diamond.toml"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("C44") && text.contains("GPa"), "{text}");
}

/// `output.profile_times` (ps) read as the macro steps of `output.profiles`: wave1d's Figs. 7
/// and 8 at 13.5 and 30 ps are its profiles 2250 and 5000 (Δt_m = 0.006 ps).
#[test]
fn profile_times_in_ps_are_read_as_macro_steps() {
    let text = std::fs::read_to_string("configs/wave1d.toml").unwrap();
    let line = text.lines().find(|l| l.starts_with("profiles = ")).unwrap();
    let s = Scene::parse(&text.replace(line, "profile_times = [30.0, 13.5]")).unwrap();
    assert_eq!(s.output.profiles, vec![2250, 5000]);
    assert_eq!(s.output.profiles, Scene::load(Path::new("configs/wave1d.toml")).unwrap().output.profiles);
    assert!(s.output.profile_times.is_empty());
}
