//! The commands that run many variants of a scene: `rk` and `sweep`.

use std::path::PathBuf;

use anyhow::Context as _;
use peribridge::error::InputError;
use peribridge::scene::{FilterKind, Scene};

use super::{load, Context};

/// `rk`'s arguments.
#[derive(clap::Args)]
pub struct RkArgs {
    pub scene: PathBuf,
    /// k h values: FROM:TO:STEP, or one value.
    #[arg(long, default_value = "0.1:3.0:0.1", value_parser = parse_kh)]
    pub kh: KhValues,
    /// Filter kinds to compare (comma separated: none, frozen, absorber).
    #[arg(long, value_delimiter = ',', default_value = "none,frozen,absorber", value_parser = parse_filter)]
    pub filters: Vec<FilterKind>,
    /// Also run each packet in pure MD (its own dispersive tail).
    #[arg(long)]
    pub baseline: bool,
    /// A strip's interface angles to a lattice row, degrees (comma separated multiples of
    /// 30 from 0 to 150; default: the scene's `regions.interface_angle`).
    #[arg(long, value_delimiter = ',', value_parser = parse_angle)]
    pub angles: Option<Vec<f64>>,
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub force: bool,
}

/// `sweep`'s arguments.
#[derive(clap::Args)]
pub struct SweepArgs {
    pub scene: PathBuf,
    /// KEY=V1,V2,… (repeatable; all combinations), e.g. filter.kind=none,absorber; keys that
    /// vary in step: KEY1,KEY2=V1a:V1b,V2a:V2b,… (regions.transition_cells,regions.filter_cells=10:6,40:36).
    #[arg(long, required = true)]
    pub vary: Vec<String>,
    /// Keep the domain the base scene's: regions.macro_points absorbs any change in the
    /// atoms of A and T (1-D), so that ε_res and e_M compare across variants.
    #[arg(long)]
    pub keep_domain: bool,
    /// e_m=VALUE or eps_res=VALUE (repeatable): name the cheapest variant within them.
    #[arg(long)]
    pub tolerance: Vec<String>,
    /// The sweep's directory [default: runs/<scene>-sweep].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing sweep directory, and run macro steps above the stable limit.
    #[arg(long)]
    pub force: bool,
    /// Runs timed per variant and baseline, the least time kept: single runs of wave1d
    /// spread over ±25 % on a shared machine. At most 100, and variants × repeats at most 2000.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub repeats: u32,
    /// No line per variant and no summary on standard output.
    #[arg(long)]
    pub quiet: bool,
}

/// At most this many values in `rk --kh`'s range.
const MAX_KH: usize = 1000;
/// At most this many runs of `rk`: k h values × filters × angles.
const MAX_RK_RUNS: usize = 3000;

/// `--kh`'s values, in order.
#[derive(Debug, Clone)]
pub struct KhValues(pub Vec<f64>);

/// FROM:TO:STEP, inclusive of TO (to 1e-9), or one value: finite and positive, at most
/// [`MAX_KH`] values.
fn parse_kh(text: &str) -> Result<KhValues, String> {
    let bad = || {
        format!("{text:?} is not accepted: FROM:TO:STEP of finite numbers with 0 < FROM ≤ TO and STEP > 0 (at most {MAX_KH} values), e.g. 0.1:3.0:0.1")
    };
    let parts: Vec<f64> = text.split(':').map(|p| p.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    if parts.iter().any(|v| !v.is_finite()) {
        return Err(bad());
    }
    match parts[..] {
        [from, to, step] if from > 0.0 && to >= from && step > 0.0 => {
            let n = (to - from) / step + 1e-9;
            if n >= MAX_KH as f64 {
                return Err(format!("{text:?} is {:.0} values; at most {MAX_KH} values are accepted: take a larger STEP", n.floor() + 1.0));
            }
            Ok(KhValues((0..=n.floor() as usize).map(|i| from + i as f64 * step).collect()))
        }
        [single] if single > 0.0 => Ok(KhValues(vec![single])),
        _ => Err(bad()),
    }
}

/// One of `--filters`.
fn parse_filter(text: &str) -> Result<FilterKind, String> {
    match text.trim() {
        "none" => Ok(FilterKind::None),
        "frozen" => Ok(FilterKind::Frozen),
        "absorber" => Ok(FilterKind::Absorber),
        other => Err(format!("{other:?} is not accepted: none, frozen or absorber")),
    }
}

/// One of `--angles`: a multiple of 30 degrees from 0 to 150.
fn parse_angle(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if (0.0..180.0).contains(&v) && v % 30.0 == 0.0 => Ok(v),
        _ => Err(format!("{:?} is not accepted: comma separated multiples of 30 degrees from 0 to 150, e.g. 0,30,90", text.trim())),
    }
}

/// Refuses a value `flag` lists twice (each would be run again, for nothing).
fn distinct<T: PartialEq + std::fmt::Display>(flag: &str, values: &[T]) -> anyhow::Result<()> {
    match values.iter().enumerate().find(|(i, v)| values[..*i].contains(v)) {
        Some((_, v)) => Err(InputError(format!("{flag}: {v} is given twice: list each value once")).into()),
        None => Ok(()),
    }
}

/// `--angles` of `rk`: a strip's interface angles (the scene's own by default); none for other
/// layouts, which refuse the flag.
fn strip_angles(scene: &Scene, given: Option<Vec<f64>>) -> anyhow::Result<Vec<f64>> {
    let strip = scene.layout() == peribridge::scene::Layout::Strip;
    match given {
        None => Ok(scene.regions.interface_angle.filter(|_| strip).into_iter().collect()),
        Some(a) if !strip => {
            let a: Vec<String> = a.iter().map(f64::to_string).collect();
            Err(InputError(format!(
                "--angles: {} is for a strip scene (regions.layout = \"strip\"); {} is not one",
                a.join(","),
                scene.name
            ))
            .into())
        }
        Some(a) => Ok(a),
    }
}

/// `peribridge rk`: the reflection sweep R(k), or R(k, θ) of a strip.
pub fn rk(args: RkArgs, ctx: &Context) -> anyhow::Result<()> {
    let RkArgs { scene, kh, filters, baseline, angles, out, force } = args;
    let s = load(&scene)?;
    let angles = strip_angles(&s, angles)?;
    let khs = kh.0;
    distinct("--angles", &angles)?;
    distinct("--filters", &filters)?;
    let runs = khs.len() * filters.len() * angles.len().max(1);
    if runs > MAX_RK_RUNS {
        return Err(InputError(format!(
            "--kh, --filters, --angles: {} k h values × {} filters × {} angles are {runs} runs; at most {MAX_RK_RUNS} are accepted",
            khs.len(),
            filters.len(),
            angles.len().max(1)
        ))
        .into());
    }
    let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/{}-rk", s.name)));
    peribridge::rk::sweep(&s, &khs, &filters, &angles, baseline, &ctx.stand_in(out.clone()), force)?;
    println!("R(k) written to {0}/rk.csv and {0}/rk.png", out.display());
    Ok(())
}

/// `peribridge sweep`: speed against accuracy over variants of a scene.
pub fn sweep(args: SweepArgs, ctx: &Context) -> anyhow::Result<()> {
    let SweepArgs { scene, vary, keep_domain, tolerance, out, force, repeats, quiet } = args;
    let base = load(&scene)?;
    let text = std::fs::read_to_string(&scene).with_context(|| format!("reading {}", scene.display()))?;
    let vary = vary.iter().map(|v| v.parse()).collect::<Result<Vec<peribridge::sweep::Variation>, _>>()?;
    peribridge::sweep::check_counts(&vary, repeats as usize)?;
    let tolerances = tolerance.iter().map(|t| t.parse()).collect::<Result<Vec<peribridge::sweep::Tolerance>, _>>()?;
    let mut variants = peribridge::sweep::variants(&text, &vary)?;
    if keep_domain {
        peribridge::sweep::keep_domain(&base, &mut variants)?;
    }
    let out = ctx.stand_in(out.unwrap_or_else(|| PathBuf::from(format!("runs/{}-sweep", base.name))));
    let done = peribridge::sweep::run(
        &variants,
        &tolerances,
        &peribridge::sweep::Options { out, force, progress: !quiet, repeats: repeats as usize },
    )?;
    if quiet {
        return Ok(());
    }
    println!("{} variants: {}/sweep.csv, sweep_macro_error.png, sweep_residual.png", done.rows.len(), done.dir.display());
    match (tolerances.is_empty(), done.cheapest) {
        (true, _) => {}
        (false, Some(i)) => println!(
            "cheapest within {}: variant {} ({}), {:.3} × pure MD; its scene: {}",
            tolerance.join(", "),
            i + 1,
            done.rows[i].label,
            done.rows[i].relative_cost.unwrap_or(f64::NAN),
            done.dir.join("cheapest.toml").display()
        ),
        (false, None) => println!("no variant is within {}", tolerance.join(", ")),
    }
    Ok(())
}
