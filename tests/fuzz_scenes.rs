//! Randomly mutated scene files (types swapped, numbers negated, zeroed, huge or 10 % larger, keys dropped):
//! every one must end in a scene or a clear error naming a field — never a panic. The valid ones
//! go on through geometry, initial state and the sampling schedule, and 25 of them through a
//! short run and its pure-MD baseline.

use std::panic::{catch_unwind, AssertUnwindSafe};

use peribridge::scene::Scene;

/// xorshift64*: deterministic, so a failure can be replayed from its index.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// One to three mutations of `key = value` lines.
fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for _ in 0..1 + rng.below(3) {
        let candidates: Vec<usize> =
            (0..lines.len()).filter(|&i| lines[i].contains(" = ") && !lines[i].trim_start().starts_with('#')).collect();
        let i = candidates[rng.below(candidates.len())];
        let (key, value) = lines[i].split_once(" = ").map(|(k, v)| (k.to_string(), v.to_string())).unwrap();
        let value = value.split('#').next().unwrap_or("").trim().to_string();
        let number = value.trim_matches(|c| c == '[' || c == ']').split(',').next().unwrap_or("").trim().to_string();
        lines[i] = match rng.below(10) {
            0 => String::new(),
            1 => format!("{key} = \"x\""),
            2 => format!("{key} = true"),
            3 => format!("{key} = [{value}]"),
            4 => format!("{key} = {}", value.replacen(&number, &format!("-{number}"), 1)),
            5 => format!("{key} = {}", value.replacen(&number, "0", 1)),
            6 => format!("{key} = {}", value.replacen(&number, "1e300", 1)),
            7 => format!("{key} = {}", value.replacen(&number, "1e9", 1)),
            // A plausible edit (a number 10 % larger), which keeps many scenes valid.
            8 => match number.parse::<f64>() {
                Ok(x) => format!("{key} = {}", value.replacen(&number, &format!("{:?}", x * 1.1), 1)),
                Err(_) => format!("{key} = {value}"),
            },
            _ => format!("{key} = {}", value.replacen(&number, "nan", 1)),
        };
    }
    lines.join("\n")
}

#[test]
fn a_thousand_mutated_scenes_end_in_a_scene_or_a_clear_error() {
    let bases: Vec<String> = ["configs/wave1d.toml", "configs/wave1d-pd.toml", "configs/wave2d-small.toml", "configs/wavepacket1d.toml"]
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    let mut rng = Rng(0x9E3779B97F4A7C15);
    let (mut valid, mut errors, mut checked) = (0, 0, 0);
    for case in 0..1200 {
        let text = mutate(&bases[case % bases.len()], &mut rng);
        if std::env::var_os("FUZZ_TRACE").is_some() {
            eprintln!("case {case}");
        }
        let outcome = catch_unwind(AssertUnwindSafe(|| match Scene::parse(&text) {
            Ok(s) => {
                let g = s.geometry();
                let _ = peribridge::initial::initial_state(&s, &g);
                let _ = s.stops();
                Ok(s)
            }
            Err(e) => Err(e.to_string()),
        }));
        match outcome {
            Err(_) => panic!("case {case} panicked on:\n{text}"),
            Ok(Err(message)) => {
                assert!(message.starts_with("scene: "), "case {case}: unclear error {message:?}");
                errors += 1;
            }
            Ok(Ok(s)) => {
                valid += 1;
                // A short run of a sample (its first 200 MD steps, in the mode `run` picks), then
                // its baseline: an error is fine, a panic or an abort is not.
                if checked < 25 {
                    let mut short = s.clone();
                    short.time.duration = (200.0 * short.time.md_step).max(short.time.macro_step);
                    short.output.profiles.clear();
                    short.output.residual_times.clear();
                    short.output.energy_interval = Some(short.time.macro_step);
                    let tmp = tempfile::tempdir().unwrap();
                    let opts = |d: &str| peribridge::output::RunOptions {
                        out: Some(tmp.path().join(d)),
                        force: false,
                        progress: false,
                        setup_only: false,
                    };
                    let r = catch_unwind(AssertUnwindSafe(|| {
                        let run = peribridge::run::run(&short, &opts("run")).map(|_| ());
                        let base = peribridge::baseline::run(&short, &opts("base")).map(|_| ());
                        (run, base)
                    }));
                    match r {
                        Ok((run, base)) => eprintln!(
                            "case {case}: run {:?}, baseline {:?}",
                            run.err().map(|e| e.to_string()),
                            base.err().map(|e| e.to_string())
                        ),
                        Err(_) => panic!("case {case}: a run panicked on:\n{text}"),
                    }
                    checked += 1;
                }
            }
        }
    }
    eprintln!("1200 mutated scenes: {valid} valid, {errors} rejected with a field-naming message, {checked} run for 200 steps (and their baselines)");
    assert!(valid > 50 && errors > 500, "{valid} valid, {errors} errors: the mutations are not exercising both paths");
}

/// Every string field of every shipped scene, with a line break, another control character or a
/// LAMMPS metacharacter put into its value: each is refused with a field-naming message (every
/// string a scene holds is a name, a keyword, or the arguments of one LAMMPS command).
#[test]
fn line_breaks_and_control_characters_in_every_string_field_are_refused() {
    let injections =
        ["\\n", "\\r", "\\r\\n", "\\u2028", "\\u2029", "\\u0085", "\\u000b", "\\u000c", "\\t", "\\u0000", "\\u001b", " &", "${x}", " #"];
    let mut refused = 0;
    for path in [
        "configs/wave1d.toml",
        "configs/wave1d-eam.toml",
        "configs/wave2d-small.toml",
        "configs/wavepacket1d.toml",
        "configs/ni3al-l12.toml",
    ] {
        let text = std::fs::read_to_string(path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            // Every "…" literal on a `key = …` line (inline tables and arrays included).
            let quotes: Vec<usize> = line.match_indices('"').map(|(k, _)| k).collect();
            if line.trim_start().starts_with('#') || !line.contains(" = ") {
                continue;
            }
            for pair in quotes.chunks_exact(2) {
                let (open, close) = (pair[0], pair[1]);
                for inj in injections {
                    for at in [open + 1, close] {
                        let mut edited = lines.clone();
                        let new_line = format!("{}{inj}{}", &line[..at], &line[at..]);
                        edited[i] = &new_line;
                        let scene = edited.join("\n");
                        match Scene::parse(&scene) {
                            Ok(_) => panic!("{path}:{}: {new_line:?} was accepted", i + 1),
                            Err(e) => assert!(e.to_string().starts_with("scene: "), "{path}:{}: unclear error {e}", i + 1),
                        }
                        refused += 1;
                    }
                }
            }
        }
    }
    eprintln!("{refused} injected string values refused");
    assert!(refused > 500, "only {refused} injections: the scenes' string fields were not found");
}
