//! Every count a command line sets is bounded (the hardening issue, item 6): a range, a list,
//! a product of runs or a number of repeats beyond its limit is refused with exit 2 naming the
//! flag and the limit, before anything runs or is written.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

fn config(name: &str) -> String {
    format!("{}/configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Runs peribridge with `args` in `dir`, which must end within 20 s (it is killed otherwise),
/// and asserts exit 2, stderr naming each of `words`, and `dir` left empty.
fn refused<S: AsRef<std::ffi::OsStr>>(dir: &Path, args: &[S], words: &[&str]) {
    let what = args.iter().map(|a| a.as_ref().to_string_lossy()).collect::<Vec<_>>().join(" ");
    let mut child = Command::new(BIN).current_dir(dir).args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("{what}: still running after 20 s: the count was not refused up front");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{what}: expected exit 2: {err}");
    for w in words {
        assert!(err.contains(w), "{what}: stderr must name {w:?}: {err}");
    }
    let left: Vec<_> = std::fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name()).collect();
    assert!(left.is_empty(), "{what}: left {left:?}");
}

#[test]
fn rk_ranges_and_lists_are_bounded_and_finite() {
    let tmp = tempfile::tempdir().unwrap();
    let (wave, strip) = (config("wavepacket1d.toml"), config("strip2d.toml"));
    for kh in ["0.1:3.0:1e-12", "0.1:3.0:1e-7", "0.1:3.0:0.001"] {
        refused(tmp.path(), &["rk", &wave, "--out", "r", "--kh", kh], &["--kh", "at most 1000 values"]);
    }
    for kh in ["0.1:inf:0.1", "inf", "0.1:3.0:nan", "0.1:3.0:0", "0.1:3.0:-0.1", "nan"] {
        refused(tmp.path(), &["rk", &wave, "--out", "r", "--kh", kh], &["--kh", "finite"]);
    }
    refused(tmp.path(), &["rk", &wave, "--out", "r", "--filters", "none,none"], &["--filters", "none is given twice"]);
    refused(tmp.path(), &["rk", &strip, "--out", "r", "--angles", "0,30,0"], &["--angles", "0 is given twice"]);
    // Each value a packet the scene holds, checked before any run: 1e-6 allocated 4.9e18 bytes,
    // 2e-5 gave a meaningless R, 1000 and the strip's default 0.1 failed after running.
    for kh in ["1e-6", "1e-320", "0.00002"] {
        refused(tmp.path(), &["rk", &wave, "--out", "r", "--kh", kh], &["--kh", "spectrum is no longer one k", "take k h ≥ 0.090"]);
    }
    refused(tmp.path(), &["rk", &wave, "--out", "r", "--kh", "1000"], &["--kh 1000", "zone edge"]);
    // Just inside the zone edge the group velocity goes to 0 and the run's length without bound.
    refused(tmp.path(), &["rk", &wave, "--out", "r", "--kh", "15.7"], &["--kh 15.7", "group velocity", "at most 10×"]);
    refused(tmp.path(), &["rk", &strip, "--out", "r", "--angles", "0"], &["--kh 0.1 at 0°", "too short for a packet"]);
}

#[test]
fn sweep_values_products_and_repeats_are_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let wave = config("wave1d.toml");
    let sweep = |extra: &[&str]| -> Vec<String> {
        ["sweep", wave.as_str(), "--quiet", "--out", "s"].iter().chain(extra).map(|a| a.to_string()).collect()
    };
    refused(tmp.path(), &sweep(&["--vary", "filter.kind=none", "--repeats", "1000000000"]), &["--repeats", "1..=100"]);
    let many: Vec<String> = (0..3000).map(|k| (10 + k).to_string()).collect();
    let many = format!("regions.transition_cells={}", many.join(","));
    refused(tmp.path(), &sweep(&["--vary", &many]), &["--vary", "3000 variants", "at most 1000"]);
    let cells = |key: &str| format!("{key}={}", (0..180).map(|k| (10 + k).to_string()).collect::<Vec<_>>().join(","));
    let product = [cells("regions.transition_cells"), cells("regions.filter_cells")];
    refused(tmp.path(), &sweep(&["--vary", &product[0], "--vary", &product[1]]), &["--vary", "32400 variants", "at most 1000"]);
    // Within the variants' bound, but not the timed runs' (variants × repeats).
    let some = format!("regions.transition_cells={}", (0..50).map(|k| (10 + k).to_string()).collect::<Vec<_>>().join(","));
    refused(tmp.path(), &sweep(&["--vary", &some, "--repeats", "100"]), &["--repeats", "50 variants × 100 repeats", "2000"]);
}
