//! `peribridge sweep SCENE --vary KEY=V1,V2,…`: the speed–accuracy chart of docs/design.md section 5.
//! Every combination of the varied scene keys is run (coupled, or pure PD when it has no atoms)
//! and compared with its own pure-MD baseline (one baseline per distinct MD scene, shared by
//! variants that differ only in what the baseline does not see: filter, join, PD and transition
//! settings). Each variant gives its cost relative to that baseline — pure MD is 1 — and its
//! errors: the residual energy's excess over pure MD at each `output.residual_times`, and the
//! macro error at each profile step. A variant that LAMMPS or the scene checks refuse, or that
//! blows up, is a row with its diagnosis (that is where a method stops being stable), not the
//! end of the sweep. With `--tolerance`, the cheapest variant within every bound is named:
//! what "model no more than a scene needs" means in numbers, and written as a ready scene file,
//! `cheapest.toml` (`peribridge run SWEEP/cheapest.toml` runs it).
//!
//! Writes `sweep.csv`, `sweep.json`, `sweep_macro_error.png` and `sweep_residual.png` (error
//! against relative cost), `cheapest.toml` when a variant meets the tolerances, and every run
//! directory under `runs/` and `baselines/`, all in one directory renamed into place when the
//! sweep is complete.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use serde_json::{json, Value};

use crate::compare;
use crate::error::InputError;
use crate::lattice::LatticeKind;
use crate::output::summary::{self, Summary};
use crate::output::{Claim, RunDir, RunOptions};
use crate::scene::{Layout, Scene};

/// Scene keys varied together, and the values they take, as the command line gives them.
#[derive(Debug, Clone)]
pub struct Variation {
    /// Dotted paths of scene keys, e.g. `regions.transition_cells`; several keys vary in step.
    pub keys: Vec<String>,
    /// One value per key for each setting.
    pub values: Vec<Vec<toml::Value>>,
}

impl std::str::FromStr for Variation {
    type Err = InputError;

    /// `KEY=V1,V2,…`, or `KEY1,KEY2=V1a:V1b,V2a:V2b,…` for keys that vary in step; each value is
    /// read as TOML (`40`, `0.006`, `true`, `[5]`), else as a string (`absorber`).
    fn from_str(text: &str) -> Result<Self, InputError> {
        let usage = || {
            InputError(format!(
                "--vary: expected KEY=V1,V2,… or KEY1,KEY2=V1a:V1b,V2a:V2b,… (e.g. regions.transition_cells,regions.filter_cells=10:6,40:36), got `{text}`"
            ))
        };
        let (keys, list) = text.split_once('=').ok_or_else(usage)?;
        let keys: Vec<String> = keys.split(',').map(|k| k.trim().to_string()).collect();
        if keys.iter().any(|k| k.is_empty() || k.split('.').any(str::is_empty)) || list.trim().is_empty() {
            return Err(usage());
        }
        let values = split_values(list)
            .into_iter()
            .map(|setting| {
                let parts: Vec<&str> = setting.split(':').map(str::trim).collect();
                if parts.len() != keys.len() || parts.iter().any(|p| p.is_empty()) {
                    return Err(usage());
                }
                Ok(parts.into_iter().map(value).collect())
            })
            .collect::<Result<_, _>>()?;
        Ok(Variation { keys, values })
    }
}

/// A command-line value as TOML, or else as a string.
fn value(text: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

/// Splits `a,b,[c,d]` at the commas outside brackets.
fn split_values(list: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0i32, 0);
    for (i, ch) in list.char_indices() {
        match ch {
            '[' => depth += 1,
            ']' => depth -= 1,
            ',' if depth == 0 => {
                out.push(list[start..i].trim());
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(list[start..].trim());
    out
}

/// An upper bound on one error of the chart (`--tolerance NAME=VALUE`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    /// The largest defined macro error over the profile steps.
    MacroError(f64),
    /// The largest excess of ε_res over pure MD over the residual times.
    ResidualExcess(f64),
}

impl std::str::FromStr for Tolerance {
    type Err = InputError;

    fn from_str(text: &str) -> Result<Self, InputError> {
        let bad = || InputError(format!("--tolerance: expected e_m=VALUE or eps_res=VALUE (a positive number), got `{text}`"));
        let (name, value) = text.split_once('=').ok_or_else(bad)?;
        let value: f64 = value.trim().parse().map_err(|_| bad())?;
        if !(value > 0.0 && value.is_finite()) {
            return Err(bad());
        }
        match name.trim() {
            "e_m" => Ok(Tolerance::MacroError(value)),
            "eps_res" => Ok(Tolerance::ResidualExcess(value)),
            _ => Err(bad()),
        }
    }
}

/// One variant of the sweep: its settings, and its scene.
pub struct Variant {
    /// `key=value` of every varied key.
    pub label: String,
    pub scene: Scene,
}

/// At most this many variants (the product of every `--vary`'s count of values).
pub const MAX_VARIANTS: usize = 1000;
/// At most this many timed runs of variants (variants × `--repeats`; as many again of baselines).
pub const MAX_TIMED_RUNS: usize = 2000;

/// Refuses `variations` of more than [`MAX_VARIANTS`] variants, and more than
/// [`MAX_TIMED_RUNS`] variants × `repeats`, before any variant is made.
pub fn check_counts(variations: &[Variation], repeats: usize) -> Result<(), InputError> {
    let variants = variations.iter().fold(1usize, |n, v| n.saturating_mul(v.values.len()));
    if variants > MAX_VARIANTS {
        return Err(InputError(format!("--vary: its combinations are {variants} variants; at most {MAX_VARIANTS} are accepted")));
    }
    if variants * repeats > MAX_TIMED_RUNS {
        return Err(InputError(format!(
            "--repeats: {variants} variants × {repeats} repeats are {} timed runs; at most {MAX_TIMED_RUNS} are accepted: fewer repeats or variants",
            variants * repeats
        )));
    }
    Ok(())
}

/// Every combination of `variations` applied to the scene text `base` (the first key varies
/// slowest), each parsed and validated. A bad key or value is refused here, naming the variant,
/// before anything runs.
pub fn variants(base: &str, variations: &[Variation]) -> Result<Vec<Variant>> {
    let table: toml::Table = toml::from_str(base).map_err(InputError::from)?;
    let mut seen = std::collections::HashSet::new();
    if let Some(key) = variations.iter().flat_map(|v| &v.keys).find(|k| !seen.insert(k.as_str())) {
        return Err(InputError(format!("--vary: `{key}` is varied twice; give all its values in one --vary")).into());
    }
    let mut combos: Vec<Vec<(&str, &toml::Value)>> = vec![Vec::new()];
    for v in variations {
        combos = combos
            .into_iter()
            .flat_map(|c| v.values.iter().map(move |x| [c.clone(), v.keys.iter().map(String::as_str).zip(x).collect()].concat()))
            .collect();
    }
    let mut out = Vec::new();
    for (k, combo) in combos.iter().enumerate() {
        let label = combo.iter().map(|(key, v)| format!("{key}={}", show(v))).collect::<Vec<_>>().join("; ");
        let fail = |e: &dyn std::fmt::Display| InputError(format!("sweep variant {} ({label}): {e}", k + 1));
        let mut t = table.clone();
        for (key, value) in combo {
            set(&mut t, key, (*value).clone()).map_err(|e| fail(&e))?;
        }
        let text = toml::to_string(&t).map_err(InputError::from)?;
        let scene = Scene::parse(&text).map_err(|e| fail(&e))?;
        scene.check_runnable().map_err(|e| fail(&e))?;
        if !scene.is_pure_pd() {
            crate::run::coupled::check_coupled(&scene).map_err(|e| fail(&format!("{e:#}")))?;
        }
        // A variant no mode would run (its baseline refused as well) is bad input, not a row.
        if let Some(e) = crate::check::judge(&scene)?.refusal() {
            return Err(fail(&format!("{e:#}")).into());
        }
        out.push(Variant { label, scene });
    }
    Ok(out)
}

/// Makes every variant's domain the base scene's (1-D, `one_sided`): `regions.macro_points`
/// takes up any change in the atoms of A and T, so that the errors of the variants compare
/// (docs/design.md section 4: A and the domain end fixed).
pub fn keep_domain(base: &Scene, variants: &mut [Variant]) -> Result<()> {
    let n0 = base.geometry().sites.len() as i64;
    for (k, v) in variants.iter_mut().enumerate() {
        let s = &v.scene;
        let fail = |m: String| InputError(format!("sweep variant {} ({}): --keep-domain: {m}", k + 1, v.label));
        if s.lattice.kind != LatticeKind::Chain || s.layout() != Layout::OneSided {
            return Err(fail("only a chain with layout = \"one_sided\" keeps its domain this way".into()).into());
        }
        let (n, c) = (s.geometry().sites.len() as i64, s.regions.cell[0] as i64);
        let diff = n0 - n;
        if diff == 0 {
            continue;
        }
        let m = s.regions.macro_points[0] as i64 + diff / c;
        if diff % c != 0 || m < 1 {
            return Err(fail(format!(
                "the variant has {n} sites against the base scene's {n0}: M ({} points of {c} atoms) cannot make up {diff:+} sites in whole points",
                s.regions.macro_points[0]
            ))
            .into());
        }
        let mut scene = s.clone();
        scene.regions.macro_points[0] = m as usize;
        let text = toml::to_string(&scene).map_err(InputError::from)?;
        v.scene = Scene::parse(&text).map_err(|e| fail(e.to_string()))?;
        v.label = format!("{} (macro_points={m})", v.label);
    }
    Ok(())
}

fn show(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Sets the dotted `key` of `table` to `value`, creating the tables on the way. A scalar given
/// for an array-valued key becomes a one-element array (`regions.cell=3` for `cell = [3]`).
fn set(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let (last, path) = parts.split_last().expect("a key has a part");
    let mut t = table;
    for (i, p) in path.iter().enumerate() {
        let entry = t.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry.as_table_mut().ok_or_else(|| format!("`{}` is a value, not a table of keys", parts[..=i].join(".")))?;
    }
    let value = match (t.get(*last), value) {
        (Some(toml::Value::Array(_)), v @ (toml::Value::Integer(_) | toml::Value::Float(_))) => toml::Value::Array(vec![v]),
        (_, v) => v,
    };
    t.insert(last.to_string(), value);
    Ok(())
}

/// The part of a scene its pure-MD baseline depends on: the scene with what the baseline never
/// reads (filter, join, PD and transition settings, filter cells, the Cauchy–Born source)
/// reset, as JSON. Variants with equal keys share one baseline.
fn baseline_key(scene: &Scene) -> Result<String> {
    let mut v = serde_json::to_value(scene)?;
    for path in [
        &["filter"][..],
        &["coupling"],
        &["peridynamics"],
        &["time", "transition"],
        &["regions", "filter_cells"],
        &["material", "cauchy_born"],
        &["material", "table_range"],
        &["material", "relax_basis"],
        &["name"],
    ] {
        let (last, parents) = path.split_last().expect("non-empty");
        let mut node = &mut v;
        for p in parents {
            node = &mut node[*p];
        }
        if let Some(obj) = node.as_object_mut() {
            obj.remove(*last);
        }
    }
    Ok(v.to_string())
}

/// How a variant ended; in sweep.csv and sweep.json `ok`, `refused: …` or `failed: …`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Status {
    /// It ran, was timed and compared with its baseline.
    Ok,
    /// Bad input for this variant (a scene check, LAMMPS refusing a command, a macro step above
    /// the stable limit without --force): why.
    Refused(String),
    /// Its baseline, its run (a blow-up, LAMMPS), a timing repeat or the comparison failed: why.
    Failed(String),
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Status::Ok => f.write_str("ok"),
            Status::Refused(why) => write!(f, "refused: {why}"),
            Status::Failed(why) => write!(f, "failed: {why}"),
        }
    }
}

impl serde::Serialize for Status {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// What one variant gave.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    pub label: String,
    pub status: Status,
    /// Seconds stepping (LAMMPS and coupler), the least over the repeats, and the same over the baseline's.
    pub seconds: Option<f64>,
    pub relative_cost: Option<f64>,
    /// ε_res − ε_res,MD at each residual time (ps).
    pub residual_excess: Vec<(f64, Option<f64>)>,
    /// e_M at each profile step (None where undefined: the baseline's M at rest).
    pub macro_error: Vec<(u64, Option<f64>)>,
    /// The PD body's stable macro step 2/ω_max (ps), against the variant's `time.macro_step`.
    pub stable_macro_step: Option<f64>,
    pub macro_step: f64,
    /// The variant's run directory and its baseline's, relative to the sweep's.
    pub run_dir: Option<String>,
    pub baseline_dir: Option<String>,
}

impl Row {
    fn worst_macro_error(&self) -> Option<f64> {
        self.macro_error.iter().filter_map(|e| e.1).reduce(f64::max)
    }
    fn worst_residual_excess(&self) -> Option<f64> {
        self.residual_excess.iter().filter_map(|e| e.1).reduce(f64::max)
    }
    /// Whether the row meets every tolerance (a missing error meets none).
    pub fn meets(&self, tolerances: &[Tolerance]) -> bool {
        self.status == Status::Ok
            && tolerances.iter().all(|t| match *t {
                Tolerance::MacroError(b) => self.worst_macro_error().is_some_and(|e| e <= b),
                Tolerance::ResidualExcess(b) => self.worst_residual_excess().is_some_and(|e| e <= b),
            })
    }
}

/// The finished sweep.
pub struct Outcome {
    pub dir: PathBuf,
    pub rows: Vec<Row>,
    /// Index of the cheapest row within the tolerances (when tolerances were given).
    pub cheapest: Option<usize>,
}

/// Options of a sweep.
pub struct Options {
    pub out: PathBuf,
    /// Replace an existing sweep directory, and run macro steps above the stable limit.
    pub force: bool,
    /// One line per variant on stderr.
    pub progress: bool,
    /// Runs timed per variant and per baseline, the least time kept (at least 1).
    pub repeats: usize,
}

/// Runs the sweep of `variants` (see [`variants`]) into `opts.out`.
pub fn run(variants: &[Variant], tolerances: &[Tolerance], opts: &Options) -> Result<Outcome> {
    if variants.is_empty() {
        bail!(InputError("sweep: no variants (give at least one --vary KEY=V1,…)".into()));
    }
    crate::interrupt::install();
    let dir = RunDir::create(Claim::new(&opts.out, opts.force).map_err(InputError::from)?, "sweep").map_err(InputError::from)?;
    // Baselines by key: their directory (relative to the sweep's) and summary, or why not.
    let mut baselines: HashMap<String, Result<Base, String>> = HashMap::new();
    let mut rows = Vec::new();
    for (k, v) in variants.iter().enumerate() {
        let stopped = |e| crate::interrupt::restate(e, &format!("at variant {} of {}", k + 1, variants.len()));
        let key = baseline_key(&v.scene)?;
        if !baselines.contains_key(&key) {
            let name = format!("baselines/{:02}", baselines.len());
            let at = |out| RunOptions { out: Some(out), force: false, progress: false, setup_only: false };
            let base = crate::baseline::run(&v.scene, &at(dir.path(&name))).and_then(|o| {
                let summary = o.summary()?.clone();
                let seconds = least_seconds(&dir, &summary, opts.repeats, |out| crate::baseline::run(&v.scene, &at(out)))?;
                Ok(Base { dir: name, summary, seconds })
            });
            let base = match base {
                Err(e) if crate::interrupt::is(&e) => return Err(stopped(e)),
                b => b.map_err(|e| format!("baseline: {e:#}")),
            };
            baselines.insert(key.clone(), base);
        }
        let row = one(v, &dir, &format!("runs/{:02}", k + 1), baselines[&key].clone(), opts).map_err(stopped)?;
        if opts.progress {
            eprintln!("sweep [{}/{}] {}: {}", k + 1, variants.len(), v.label, summary_line(&row));
        }
        rows.push(row);
    }
    let cheapest = if tolerances.is_empty() {
        None
    } else {
        rows.iter()
            .enumerate()
            .filter(|(_, r)| r.meets(tolerances) && r.relative_cost.is_some())
            .min_by(|a, b| a.1.relative_cost.partial_cmp(&b.1.relative_cost).expect("finite costs"))
            .map(|(i, _)| i)
    };
    write_outputs(&dir, &rows, tolerances, cheapest)?;
    if let Some(i) = cheapest {
        dir.write_text("cheapest.toml", &cheapest_scene(&variants[i], i, &rows[i], tolerances)?)?;
    }
    Ok(Outcome { dir: dir.finish()?, rows, cheapest })
}

/// The scene file of the cheapest variant within the tolerances: the variant's scene as the
/// sweep ran it (its `name` with `-cheapest` appended, so that its default run directory is
/// not the base scene's), after a comment that says where it came from and what it meets.
fn cheapest_scene(v: &Variant, i: usize, row: &Row, tolerances: &[Tolerance]) -> Result<String> {
    let mut scene = v.scene.clone();
    scene.name = format!("{}-cheapest", scene.name);
    let bounds: Vec<String> = tolerances
        .iter()
        .map(|t| match t {
            Tolerance::MacroError(b) => format!("e_m={b}"),
            Tolerance::ResidualExcess(b) => format!("eps_res={b}"),
        })
        .collect();
    let cost = row.relative_cost.map_or("?".into(), |c| format!("{c:.3}"));
    let text = toml::to_string(&scene).map_err(InputError::from)?;
    // The file must be what `run` accepts: checked here, not by the user's first run.
    Scene::parse(&text).and_then(|s| s.check_runnable()).map_err(|e| InputError(format!("cheapest.toml: {e}")))?;
    Ok(format!(
        "# The cheapest variant of a `peribridge sweep` within {}: variant {} ({}), {cost} × pure MD.\n\
         # Run it with `peribridge run cheapest.toml`; its errors are in sweep.csv, row {}.\n{text}",
        bounds.join(", "),
        i + 1,
        v.label,
        i + 1
    ))
}

/// A variant's pure-MD baseline: its directory relative to the sweep's, its summary, and its
/// least stepping time over the repeats.
#[derive(Clone)]
struct Base {
    dir: String,
    summary: Summary,
    seconds: f64,
}

/// Seconds stepping (LAMMPS and coupler) in a run's summary.
fn stepping_seconds(summary: &Summary) -> f64 {
    summary.metrics.lammps_seconds + summary.metrics.coupler_seconds
}

/// The least stepping time of `first` and `repeats − 1` more runs by `again` into scratch
/// directories of `sweep`, removed after. The runs are deterministic, so only their clocks
/// differ; the least, because whatever else the machine does only ever adds time (single
/// wave1d runs spread over ±25 %).
fn least_seconds(sweep: &RunDir, first: &Summary, repeats: usize, again: impl Fn(PathBuf) -> Result<summary::Outcome>) -> Result<f64> {
    let mut least = stepping_seconds(first);
    for r in 1..repeats {
        let scratch = sweep.path(&format!("timing-{r}"));
        let outcome = again(scratch.clone());
        if scratch.exists() {
            std::fs::remove_dir_all(&scratch).with_context(|| format!("removing {}", scratch.display()))?;
        }
        least = least.min(stepping_seconds(outcome?.summary()?));
    }
    Ok(least)
}

/// Runs one variant into `sweep`'s `name` against its baseline (or the baseline's failure): a
/// row, whatever the variant did, unless a signal stopped it.
fn one(v: &Variant, sweep: &RunDir, name: &str, base: Result<Base, String>, opts: &Options) -> Result<Row> {
    let s = &v.scene;
    let mut row = Row {
        label: v.label.clone(),
        // Until a step below fails.
        status: Status::Ok,
        seconds: None,
        relative_cost: None,
        residual_excess: s.output.residual_times.iter().map(|&t| (t, None)).collect(),
        macro_error: s.output.profiles.iter().map(|&p| (p, None)).collect(),
        stable_macro_step: None,
        macro_step: s.time.macro_step,
        run_dir: None,
        baseline_dir: None,
    };
    let base = match base {
        Ok(b) => b,
        Err(e) => {
            row.status = Status::Failed(e);
            return Ok(row);
        }
    };
    row.baseline_dir = Some(base.dir.clone());
    let at = |out| RunOptions { out: Some(out), force: opts.force, progress: false, setup_only: false };
    let outcome = match crate::run::run(s, &at(sweep.path(name))) {
        Ok(o) => o,
        Err(e) if crate::interrupt::is(&e) => return Err(e),
        Err(e) => {
            let why = format!("{e:#}");
            row.status = if e.downcast_ref::<InputError>().is_some() { Status::Refused(why) } else { Status::Failed(why) };
            return Ok(row);
        }
    };
    row.run_dir = Some(name.to_string());
    let summary = outcome.summary()?;
    row.stable_macro_step = summary.metrics.stable_macro_step;
    match least_seconds(sweep, summary, opts.repeats, |out| crate::run::run(s, &at(out))) {
        Ok(seconds) => {
            row.seconds = Some(seconds);
            row.relative_cost = Some(seconds / base.seconds);
        }
        Err(e) if crate::interrupt::is(&e) => return Err(e),
        Err(e) => {
            row.status = Status::Failed(format!("timing repeat: {e:#}"));
            return Ok(row);
        }
    }
    for (t, excess) in &mut row.residual_excess {
        *excess = summary.metrics.residual_energy_at(*t).zip(base.summary.metrics.residual_energy_at(*t)).map(|(a, b)| a - b);
    }
    match compare::compare(&outcome.dir, &sweep.path(&base.dir)) {
        Ok(errors) => {
            for (step, e) in errors {
                if let Some(slot) = row.macro_error.iter_mut().find(|(p, _)| *p == step) {
                    slot.1 = e.value();
                }
            }
        }
        Err(e) => row.status = Status::Failed(format!("compare: {e:#}")),
    }
    Ok(row)
}

fn summary_line(r: &Row) -> String {
    if r.status != Status::Ok {
        return r.status.to_string();
    }
    let num = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.3e}"));
    format!(
        "cost {} × pure MD, e_M {}, ε_res excess {}",
        r.relative_cost.map_or("—".into(), |c| format!("{c:.3}")),
        r.macro_error.iter().map(|(s, e)| format!("{}@{s}", num(*e))).collect::<Vec<_>>().join(" "),
        r.residual_excess.iter().map(|(t, e)| format!("{}@{t}ps", num(*e))).collect::<Vec<_>>().join(" ")
    )
}

fn write_outputs(dir: &RunDir, rows: &[Row], tolerances: &[Tolerance], cheapest: Option<usize>) -> Result<()> {
    // Columns by position: variants may vary the profile steps (with time.macro_step) or the
    // residual times, so each error comes with the time (ps) it was taken at.
    let profiles = rows.iter().map(|r| r.macro_error.len()).max().unwrap_or(0);
    let residuals = rows.iter().map(|r| r.residual_excess.len()).max().unwrap_or(0);
    let mut csv = String::from("variant,label,status,relative_cost,seconds,macro_step,stable_macro_step");
    for k in 1..=profiles {
        let _ = write!(csv, ",profile_{k}_ps,macro_error_{k}");
    }
    for k in 1..=residuals {
        let _ = write!(csv, ",residual_{k}_ps,residual_excess_{k}");
    }
    csv.push('\n');
    let num = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6e}"));
    let quote = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    for (k, r) in rows.iter().enumerate() {
        let _ = write!(
            csv,
            "{},{},{},{},{},{},{}",
            k + 1,
            quote(&r.label),
            quote(&r.status.to_string()),
            num(r.relative_cost),
            num(r.seconds),
            r.macro_step,
            num(r.stable_macro_step)
        );
        let cells = |n: usize, taken: Vec<(f64, Option<f64>)>| -> String {
            (0..n).map(|i| taken.get(i).map_or(",,".into(), |(t, e)| format!(",{},{}", num(Some(*t)), num(*e)))).collect()
        };
        csv += &cells(profiles, r.macro_error.iter().map(|&(step, e)| (step as f64 * r.macro_step, e)).collect());
        csv += &cells(residuals, r.residual_excess.clone());
        csv.push('\n');
    }
    std::fs::write(dir.path("sweep.csv"), csv).context("writing sweep.csv")?;
    let tol: Vec<Value> = tolerances
        .iter()
        .map(|t| match t {
            Tolerance::MacroError(b) => json!({ "e_m": b }),
            Tolerance::ResidualExcess(b) => json!({ "eps_res": b }),
        })
        .collect();
    dir.write_json(
        "sweep.json",
        &json!({ "rows": rows, "tolerances": tol, "cheapest": cheapest.map(|i| json!({ "variant": i + 1, "label": rows[i].label })) }),
    )?;
    let chart = |name: &str, title: &str, y: &str, error: &dyn Fn(&Row) -> Option<f64>| -> Result<()> {
        let points: Vec<(String, (f64, f64))> = rows
            .iter()
            .enumerate()
            .filter_map(|(k, r)| Some((format!("{}: {}", k + 1, r.label), (r.relative_cost?, error(r).filter(|e| *e > 0.0)?.log10()))))
            .collect();
        crate::output::plot::scatter_plot(
            &dir.path(name),
            &crate::output::plot::Axes { title, x: "cost / pure MD", y, marks: &[(1.0, "pure MD".to_string())] },
            &points,
        )
    };
    chart("sweep_macro_error.png", "macro error against cost", "log10 e_M (worst over the profile steps)", &Row::worst_macro_error)?;
    chart(
        "sweep_residual.png",
        "energy left in A against cost",
        "log10 (ε_res − ε_res,MD) (worst over the times)",
        &Row::worst_residual_excess,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_read_as_toml_or_as_words() {
        let v: Variation = "regions.cell=3,[5],0.5,absorber,[1,2]".parse().unwrap();
        assert_eq!(v.keys, ["regions.cell"]);
        let shown: Vec<String> = v.values.iter().map(|s| show(&s[0])).collect();
        assert_eq!(shown, ["3", "[5]", "0.5", "absorber", "[1, 2]"]);
        let linked: Variation = "regions.transition_cells, regions.filter_cells=10:6,40:36".parse().unwrap();
        assert_eq!(linked.keys, ["regions.transition_cells", "regions.filter_cells"]);
        assert_eq!(linked.values[1], [toml::Value::Integer(40), toml::Value::Integer(36)]);
        for bad in ["regions.cell", "=3", "regions..cell=3", "regions.cell=", "a,b=1:2,3", "a=1:2"] {
            assert!(bad.parse::<Variation>().unwrap_err().0.starts_with("--vary: expected KEY=V1,V2"), "{bad}");
        }
    }

    #[test]
    fn a_key_varied_twice_is_refused() {
        let base = "[filter]\nkind = \"none\"\n";
        let twice = [vary("filter.kind=none"), vary("filter.kind,filter.gamma=absorber:5")];
        let e = variants(base, &twice).err().expect("refused").to_string();
        assert!(e.contains("`filter.kind` is varied twice"), "{e}");
    }

    fn vary(text: &str) -> Variation {
        text.parse().unwrap()
    }

    #[test]
    fn tolerances_name_their_error() {
        assert_eq!("e_m=0.02".parse::<Tolerance>().unwrap(), Tolerance::MacroError(0.02));
        assert_eq!("eps_res=1e-3".parse::<Tolerance>().unwrap(), Tolerance::ResidualExcess(1e-3));
        for bad in ["e_m", "e_x=1", "e_m=-1", "eps_res=nan", "e_m=abc"] {
            assert!(bad.parse::<Tolerance>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_scalar_for_an_array_key_becomes_one_element_and_tables_are_made() {
        let mut t: toml::Table = toml::from_str("[regions]\ncell = [5]\n").unwrap();
        set(&mut t, "regions.cell", toml::Value::Integer(3)).unwrap();
        set(&mut t, "filter.kind", toml::Value::String("none".into())).unwrap();
        assert_eq!(t["regions"]["cell"], toml::Value::Array(vec![toml::Value::Integer(3)]));
        assert_eq!(t["filter"]["kind"].as_str(), Some("none"));
        assert!(set(&mut t, "regions.cell.x", toml::Value::Integer(1)).unwrap_err().contains("`regions.cell` is a value"));
    }
}
