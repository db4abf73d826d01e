//! `peribridge sweep`: variants run against shared baselines, refusals and blow-ups as rows,
//! the cheapest variant within tolerances, and bad command lines refused before anything runs.

use std::path::Path;
use std::process::Command;

use peribridge::sweep::{self, Status, Tolerance, Variation};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

fn wave1d_text() -> String {
    std::fs::read_to_string("configs/wave1d.toml").unwrap()
}

fn vary(text: &str) -> Variation {
    text.parse().unwrap()
}

#[test]
fn variants_share_their_baseline_and_reproduce_the_plain_run() {
    // filter.kind does not change the MD scene: one baseline for both variants. The absorber
    // variant is configs/wave1d.toml itself, edited and re-parsed: its figures must be those
    // of the plain `run` + `compare` to the last bit (the runs are deterministic).
    let variants = sweep::variants(&wave1d_text(), &[vary("filter.kind=none,absorber")]).unwrap();
    assert_eq!(variants.iter().map(|v| v.label.as_str()).collect::<Vec<_>>(), ["filter.kind=none", "filter.kind=absorber"]);
    let tmp = tempfile::tempdir().unwrap();
    let tolerances = [Tolerance::MacroError(0.02), Tolerance::ResidualExcess(2e-3)];
    let done =
        sweep::run(&variants, &tolerances, &sweep::Options { out: tmp.path().join("sweep"), force: false, progress: false, repeats: 2 })
            .unwrap();
    assert_eq!(std::fs::read_dir(done.dir.join("baselines")).unwrap().count(), 1, "one shared baseline");
    let mut entries: Vec<_> = std::fs::read_dir(&done.dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    entries.sort();
    assert_eq!(
        entries,
        [
            "baselines",
            "cheapest.toml",
            "peribridge-run.json",
            "runs",
            "sweep.csv",
            "sweep.json",
            "sweep_macro_error.png",
            "sweep_residual.png"
        ],
        "the timing repeats leave nothing behind"
    );
    for r in &done.rows {
        assert_eq!(r.status, Status::Ok, "{}", r.label);
        assert_eq!(r.baseline_dir.as_deref(), Some("baselines/00"));
    }

    let opts = |d: &str| peribridge::output::RunOptions { out: Some(tmp.path().join(d)), force: false, progress: false, setup_only: false };
    let scene = peribridge::scene::Scene::load(Path::new("configs/wave1d.toml")).unwrap();
    let plain = peribridge::run::run(&scene, &opts("plain")).unwrap();
    let base = peribridge::baseline::run(&scene, &opts("base")).unwrap();
    let errors = peribridge::compare::compare(&plain.dir, &base.dir).unwrap();
    let row = &done.rows[1];
    for (step, e) in errors {
        assert_eq!(row.macro_error.iter().find(|m| m.0 == step).unwrap().1, e.value(), "e_M at {step}");
    }
    let res = |o: &peribridge::run::Outcome| o.summary().unwrap().metrics.residual_energy_at(50.0).unwrap();
    assert_eq!(row.residual_excess[1], (50.0, Some(res(&plain) - res(&base))));

    // Both meet e_M ≤ 2 % and ε_res excess ≤ 2e-3 (docs/coupling.md: 0.25 %, 3.3e-4 and 4.9e-4);
    // the cheapest is the one of least relative cost.
    assert!(done.rows.iter().all(|r| r.meets(&tolerances)));
    let least = (0..2).min_by(|&a, &b| done.rows[a].relative_cost.partial_cmp(&done.rows[b].relative_cost).unwrap());
    assert_eq!(done.cheapest, least);
    // The cheapest variant as a ready scene: the variant the sweep ran (its name aside), and
    // `run` of it gives that row's e_M to the last bit.
    let cheapest = peribridge::scene::Scene::load(&done.dir.join("cheapest.toml")).unwrap();
    let chosen = &variants[least.unwrap()].scene;
    assert_eq!(cheapest.name, format!("{}-cheapest", chosen.name));
    let mut renamed = cheapest.clone();
    renamed.name = chosen.name.clone();
    assert_eq!(toml::to_string(&renamed).unwrap(), toml::to_string(chosen).unwrap());
    let again = peribridge::run::run(&cheapest, &opts("cheapest")).unwrap();
    let errors = peribridge::compare::compare(&again.dir, &base.dir).unwrap();
    for (step, e) in errors {
        assert_eq!(
            done.rows[least.unwrap()].macro_error.iter().find(|m| m.0 == step).unwrap().1,
            e.value(),
            "cheapest.toml: e_M at {step}"
        );
    }
    // No variant leaves less than 1e-4 at 50 ps.
    assert!(!done.rows.iter().any(|r| r.meets(&[Tolerance::ResidualExcess(1e-4)])));

    let csv = std::fs::read_to_string(done.dir.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    let header = "variant,label,status,relative_cost,seconds,macro_step,stable_macro_step,profile_1_ps,macro_error_1,profile_2_ps,macro_error_2,residual_1_ps,residual_excess_1,residual_2_ps,residual_excess_2";
    assert_eq!(csv.lines().next(), Some(header));
    // Profile steps 2250 and 5000 of 0.006 ps, the residual times 30 and 50 ps.
    let absorber: Vec<&str> = csv.lines().nth(2).unwrap().split(',').collect();
    assert_eq!([absorber[7], absorber[9], absorber[11], absorber[13]], ["1.350000e1", "3.000000e1", "3.000000e1", "5.000000e1"]);
    for png in ["sweep_macro_error.png", "sweep_residual.png"] {
        assert!(std::fs::metadata(done.dir.join(png)).unwrap().len() > 1000, "{png}");
    }
}

#[test]
fn a_macro_step_beyond_the_stable_limit_is_refused_or_blows_up_as_a_row() {
    // 0.3 ps is above the PD body's 2/ω_max = 0.0951 ps (G = 4/3 with the graded junction,
    // whose 2 a0 spacing sets it; 0.219 ps on the uniform G = 1 grid): refused without --force, run with it
    // and stopped by the guard. Either way a row with its diagnosis, and the sweep goes on.
    let steps = vary("time.macro_step,output.energy_interval,output.profiles=0.006:0.03:[2250],0.3:0.3:[100]");
    let variants = sweep::variants(&wave1d_text(), &[steps]).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    for force in [false, true] {
        let out = tmp.path().join(format!("sweep-{force}"));
        let done = sweep::run(&variants, &[], &sweep::Options { out, force, progress: false, repeats: 1 }).unwrap();
        assert_eq!(done.rows[0].status, Status::Ok);
        let (status, limit) = (&done.rows[1].status, done.rows[0].stable_macro_step.unwrap());
        assert!((limit - 0.0951).abs() < 1e-3, "stable limit {limit}");
        if force {
            assert!(matches!(status, Status::Failed(why) if why.contains("blew up")), "{status}");
        } else {
            assert!(matches!(status, Status::Refused(why) if why.contains("stable limit")), "{status}");
        }
        let status = status.to_string();
        assert!(status.starts_with(if force { "failed: " } else { "refused: " }), "{status}");
        let runs: Vec<_> = std::fs::read_dir(done.dir.join("runs")).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(runs, ["01"], "the failed variant leaves no run directory");
        assert!(std::fs::read_to_string(done.dir.join("sweep.csv")).unwrap().contains(status.lines().next().unwrap()));
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(done.dir.join("sweep.json")).unwrap()).unwrap();
        assert_eq!(json["rows"][0]["status"], "ok");
        assert_eq!(json["rows"][1]["status"], status.as_str());
    }
}

#[test]
fn bad_sweep_command_lines_are_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sweep");
    let cases: [(&[&str], &str); 5] = [
        (&["--vary", "regions.transition_cells"], "--vary: expected KEY=V1,V2"),
        (&["--vary", "regions.bogus=1,2"], "sweep variant 1 (regions.bogus=1): scene:"),
        (&["--vary", "regions.transition_cells=10,40"], "`regions.filter_cells`: 36 is more than regions.transition_cells = 10"),
        (&["--vary", "filter.kind=none", "--tolerance", "e_x=1"], "--tolerance: expected e_m=VALUE or eps_res=VALUE"),
        // (Without the graded junction, which is for 5-atom cells.)
        (
            &["--vary", "regions.cell,peridynamics.grading=25:[]", "--keep-domain"],
            "--keep-domain: the variant has 4350 sites against the base scene's 1250",
        ),
    ];
    for (args, message) in cases {
        let o = Command::new(BIN).args(["sweep", "configs/wave1d.toml", "--quiet", "--out"]).arg(&out).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}: nothing may be written");
    }
}

#[test]
fn a_signal_stops_a_sweep_or_a_baseline_and_leaves_nothing() {
    // SIGINT once the first variant's run directory exists: the sweep stops at the next stop
    // between LAMMPS runs, exits 130 and removes its partial directory (runs and baselines
    // inside). A baseline interrupted alone does the same.
    let tmp = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &str, &str); 2] = [
        (
            &["sweep", "configs/wave1d.toml", "--vary", "filter.kind=none,absorber,frozen", "--repeats", "1"],
            "runs/01",
            "interrupted at variant ",
        ),
        (&["baseline", "configs/wave1d.toml"], "", "interrupted at MD step "),
    ];
    for (k, (args, wait_for, message)) in cases.into_iter().enumerate() {
        let out = tmp.path().join(format!("out{k}"));
        let child = Command::new(BIN).args(args).args(["--quiet", "--out"]).arg(&out).stderr(std::process::Stdio::piped()).spawn().unwrap();
        let partial = tmp.path().join(format!(".out{k}.partial-{}", child.id()));
        let t0 = std::time::Instant::now();
        while !partial.join(wait_for).exists() {
            assert!(t0.elapsed().as_secs() < 60, "{args:?}: {} never appeared", partial.join(wait_for).display());
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(130), "{args:?}: {err}");
        assert!(err.contains(message), "{args:?}: {err}");
        let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
}
