//! The safe LAMMPS binding against the real library.

use std::cell::RefCell;
use std::rc::Rc;

use peribridge::lammps::{Lammps, LammpsError};

/// A small 3-D Morse fcc block, 4×4×4 cells (256 atoms), periodic, with an atom map.
fn fcc_block() -> Lammps {
    let mut lmp = Lammps::open_quiet().expect("open");
    lmp.commands([
        "units metal",
        "atom_style atomic",
        "atom_modify map array",
        "lattice fcc 4.05",
        "region box block 0 4 0 4 0 4",
        "create_box 1 box",
        "create_atoms 1 box",
        "mass 1 26.98",
        "pair_style morse 6.0",
        "pair_coeff * * 0.2703 1.1646 3.253",
        "timestep 0.001",
    ])
    .expect("setup");
    lmp
}

#[test]
fn bad_pair_style_carries_lammps_message() {
    let mut lmp = Lammps::open_quiet().unwrap();
    lmp.commands(["units metal", "atom_style atomic"]).unwrap();
    let err = lmp.command("pair_style bogus").unwrap_err();
    match &err {
        LammpsError::Command { command, message } => {
            assert_eq!(command, "pair_style bogus");
            assert!(message.contains("Unrecognized pair style 'bogus'"), "{message}");
        }
        other => panic!("unexpected error {other:?}"),
    }
    // The instance is still usable after an error.
    lmp.command("pair_style morse 4.0").unwrap();
}

/// The hardening issue's first defect: a line break inside one command ran the rest as a second
/// command (`shell` included). The binding refuses any string LAMMPS would read as two.
#[test]
fn a_command_with_a_line_break_or_continuation_is_refused_before_lammps_sees_it() {
    let dir = std::env::temp_dir().join(format!("peribridge-smuggle-{}", std::process::id()));
    let marker = dir.join("marker");
    std::fs::create_dir_all(&dir).unwrap();
    let mut lmp = Lammps::open_quiet().unwrap();
    lmp.commands(["units metal", "atom_style atomic"]).unwrap();
    let touch = format!("shell touch {}", marker.display());
    for sep in ["\n", "\r", "\r\n", "\u{b}", "\u{c}", "\u{85}", "\u{2028}", "\u{2029}", "\0"] {
        let err = lmp.command(&format!("pair_style morse 4.0{sep}{touch}")).unwrap_err();
        assert!(matches!(err, LammpsError::Argument(_)), "{sep:?}: {err:?}");
    }
    let err = lmp.command("pair_style morse &").unwrap_err();
    assert!(err.to_string().contains("continuation"), "{err}");
    // `commands` runs each item as one command: a multi-line item is refused too.
    assert!(lmp.commands(["pair_style morse 4.0", &format!("mass * 1.0\n{touch}")]).is_err());
    assert!(!marker.exists(), "a smuggled shell command ran");
    // The one-line form of the same command does run: the refusal is about the line break.
    lmp.command(&touch).unwrap();
    assert!(marker.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn build_info_and_settings() {
    let lmp = fcc_block();
    let info = lmp.build_info();
    assert!(info.has_exceptions, "the wheel is built with exceptions");
    assert!(info.version >= 20210929, "version {}", info.version);
    assert_eq!(lmp.natoms(), 256);
    assert_eq!(lmp.extract_setting("dimension"), 3);
    assert_eq!(lmp.extract_global("dt"), Some(0.001));
    assert_eq!(lmp.extract_global("no_such_global"), None);
}

#[test]
fn gather_scatter_subset_round_trip() {
    let mut lmp = fcc_block();
    let ids = [3, 17, 256, 1];
    let x0 = lmp.gather_subset("x", 3, &ids).unwrap();
    let moved: Vec<f64> = x0.iter().enumerate().map(|(k, x)| x + 0.01 * (k as f64 + 1.0)).collect();
    lmp.scatter_subset("x", 3, &ids, &moved).unwrap();
    let back = lmp.gather_subset("x", 3, &ids).unwrap();
    assert_eq!(back, moved, "scatter then gather returns what was written, bit for bit");
    // The full gather is ordered by id and agrees with the subset.
    let all = lmp.gather("x", 3).unwrap();
    for (k, &id) in ids.iter().enumerate() {
        let i = (id - 1) as usize;
        assert_eq!(&all[3 * i..3 * i + 3], &moved[3 * k..3 * k + 3]);
    }
    // The borrowed arrays see the same atoms.
    let atoms = lmp.atoms().unwrap();
    let local = atoms.ids.iter().position(|&t| t == 17).unwrap();
    assert_eq!(atoms.x[local].to_vec(), moved[3..6].to_vec());
    // Length mismatch is refused before reaching LAMMPS.
    assert!(matches!(lmp.scatter_subset("x", 3, &ids, &moved[..5]), Err(LammpsError::Argument(_))));
}

#[test]
fn callback_sees_every_step_and_moves_a_group() {
    let mut lmp = fcc_block();
    // Atoms 1..=8 are driven by the callback, the rest integrated by LAMMPS.
    lmp.commands(["group driven id 1:8", "group free subtract all driven", "fix nve free nve", "fix ext driven external pf/callback 1 1"])
        .unwrap();
    let seen = Rc::new(RefCell::new(Vec::<i64>::new()));
    let log = seen.clone();
    let shift = 1.0e-3;
    lmp.set_external_callback("ext", move |step| {
        log.borrow_mut().push(step.timestep);
        for (i, id) in step.ids.iter().enumerate() {
            if (1..=8).contains(id) {
                step.x[i][0] += shift;
            }
        }
        Ok(())
    })
    .unwrap();
    let before = lmp.gather_subset("x", 3, &[1, 9]).unwrap();
    lmp.command("run 10").unwrap();
    let after = lmp.gather_subset("x", 3, &[1, 9]).unwrap();
    // Called at the set-up of the run (step 0) and at every one of its 10 steps.
    assert_eq!(*seen.borrow(), (0..=10).collect::<Vec<_>>());
    // Atom 1 moved by exactly the callback's 11 shifts (it is in no integrator).
    approx::assert_relative_eq!(after[0] - before[0], 11.0 * shift, max_relative = 1e-9);
    seen.borrow_mut().clear();
    lmp.command("run 5 pre no post no").unwrap();
    // `pre no` skips the set-up call: only the 5 new steps.
    assert_eq!(*seen.borrow(), (11..=15).collect::<Vec<_>>());
}

/// A lent step borrows the caller's state only while LAMMPS runs: the steps of one
/// `with_step` call reach the caller's counter, a run outside one fails naming the fix (no
/// abort), and the lent step is gone after the call even when its body panicked.
#[test]
fn a_lent_step_sees_the_runs_of_its_call_only() {
    let mut lmp = fcc_block();
    lmp.command("fix nve all nve").unwrap();
    lmp.lent_callback_fix("lent", "all").unwrap();
    let mut seen: Vec<i64> = Vec::new();
    let mut step = |s: &mut peribridge::lammps::ExternalStep<'_>| {
        seen.push(s.timestep);
        Ok(())
    };
    lmp.with_step("lent", &mut step, |l| l.command("run 3")).unwrap().unwrap();
    // The state is the caller's again, unshared: the set-up call and the three steps.
    assert_eq!(seen, vec![0, 1, 2, 3]);
    let mut count = 0;
    let mut counting = |_: &mut peribridge::lammps::ExternalStep<'_>| {
        count += 1;
        Ok(())
    };
    let unwound = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| lmp.with_step("lent", &mut counting, |_| panic!("body"))));
    assert!(unwound.is_err());
    assert_eq!(count, 0);
    // Neither call's step outlives it (LAMMPS stops at the failure, as for a callback's error).
    let err = lmp.command("run 2").unwrap_err().to_string();
    assert!(err.contains("fix lent ran with no step lent to it"), "{err}");
    assert!(matches!(lmp.with_step("nope", &mut |_| Ok(()), |_| ()), Err(LammpsError::Argument(_))));
}

#[test]
fn callback_panic_becomes_error_and_stops_the_run() {
    let mut lmp = fcc_block();
    lmp.commands(["fix nve all nve", "fix ext all external pf/callback 1 1"]).unwrap();
    lmp.set_external_callback("ext", |step| {
        if step.timestep == 3 {
            panic!("boom at three");
        }
        Ok(())
    })
    .unwrap();
    let err = lmp.command("run 100").unwrap_err();
    match err {
        LammpsError::Callback { fix, step, message, .. } => {
            assert_eq!(fix, "ext");
            assert_eq!(step, 3);
            assert!(message.contains("boom at three"), "{message}");
        }
        other => panic!("unexpected {other:?}"),
    }
    assert!(lmp.timestep() < 100, "the run stopped early at step {}", lmp.timestep());
}

#[test]
fn callback_error_is_reported_with_its_message() {
    let mut lmp = fcc_block();
    lmp.commands(["fix nve all nve", "fix ext all external pf/callback 1 1"]).unwrap();
    lmp.set_external_callback("ext", |step| if step.timestep == 2 { Err("atoms lost".into()) } else { Ok(()) }).unwrap();
    let err = lmp.command("run 20").unwrap_err().to_string();
    assert!(err.contains("atoms lost") && err.contains("step 2"), "{err}");
}

#[test]
fn child_validation_reports_lammps_message() {
    let lmp = env!("PERIBRIDGE_LAMMPS_LMP");
    if lmp.is_empty() {
        eprintln!("no lmp executable next to this LAMMPS: skipped");
        return;
    }
    let script = "units metal\natom_style atomic\npair_style bogus\n";
    let err = peribridge::lammps::validate_in_child(std::path::Path::new(lmp), script).unwrap_err();
    assert!(err.to_string().contains("Unrecognized pair style 'bogus'"), "{err}");
    let good = "units metal\natom_style atomic\nregion b block 0 1 0 1 0 1\ncreate_box 1 b\npair_style morse 4.0\n";
    peribridge::lammps::validate_in_child(std::path::Path::new(lmp), good).unwrap();
}

/// Regression: LAMMPS initialises MPI single-threaded, and parallel tests (or threads of a
/// user's program) opening instances at once crashed in MPI_Cart_create (MPICH's context-id
/// assertion). The binding serialises every call that reaches MPI.
#[test]
fn concurrent_instances_on_threads_do_not_race_in_mpi() {
    let threads: Vec<_> = (0..4)
        .map(|_| {
            std::thread::spawn(|| {
                for _ in 0..5 {
                    let mut lmp = fcc_block();
                    lmp.commands(["fix nve all nve", "run 10"]).unwrap();
                    assert_eq!(lmp.gather("x", 3).unwrap().len(), 3 * 256);
                }
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
}

#[test]
fn forces_added_in_the_callback_act_in_their_step_only() {
    // One free atom (pair_style zero) under fix nve, pushed by F added to its force in the
    // callback at steps 0–4 only. Velocity Verlet gives Δv = Δt (½ f⁰ + f¹ + … + f⁴) / m =
    // 4.5 Δt F / m, and nothing after: the force acts in the step it is added (before fix
    // nve's second half kick) and LAMMPS clears it before the next.
    let mut lmp = Lammps::open_quiet().unwrap();
    lmp.commands([
        "units metal",
        "atom_style atomic",
        "atom_modify map array",
        "region box block -10 10 -10 10 -10 10 units box",
        "create_box 1 box",
        "create_atoms 1 single 0 0 0 units box",
        "mass 1 2.0",
        "pair_style zero 3.0",
        "pair_coeff * *",
        "timestep 0.001",
        "fix integrate all nve",
    ])
    .unwrap();
    let force = 0.5;
    lmp.callback_fix("ext", "all", move |s| {
        if s.timestep <= 4 {
            s.f[0][0] += force;
        }
        Ok(())
    })
    .unwrap();
    lmp.command("run 10").unwrap();
    let v10 = lmp.gather("v", 3).unwrap()[0];
    lmp.command("run 10 pre no").unwrap();
    let v20 = lmp.gather("v", 3).unwrap()[0];
    let expected = 4.5 * 0.001 * force * peribridge::units::FTM2V / 2.0;
    assert!((v10 - expected).abs() < 1e-12 * expected, "v after 10 steps {v10:e}, expected {expected:e}");
    assert_eq!(v10, v20, "the force must not outlive the steps it was set for");
}
