//! What the stability map measures, for any integrator of a periodic cell held at a homogeneous
//! strain (a [`Probe`]): the largest stable time step, by bisection on the growth of a seeded
//! perturbation's kinetic energy, and the exponential growth rate of a seeded perturbation.
//! Both judge growth, not blow-up: near a limit the growth is slow, and whether a run blows up
//! within its time says as much about the time as about the limit (docs/sweep.md, "Not yet").

use anyhow::Result;

use crate::diagnostics::slope;
use crate::tensor::V3;

/// A periodic cell at a held strain, in its own integrator.
pub trait Probe {
    /// Back to the strained lattice with the perturbation `seed` (Å per atom or point, zero
    /// velocity) and the time step `dt` (ps).
    fn reset(&mut self, dt: f64, seed: &[V3]) -> Result<()>;
    /// Atoms or points, and their spatial dimension.
    fn size(&self) -> (usize, usize);
    /// Advances `steps` steps. An error is a blow-up (with the guard's diagnosis).
    fn advance(&mut self, steps: u64) -> Result<()>;
    /// Kinetic energy (eV).
    fn kinetic_energy(&mut self) -> Result<f64>;
    /// Displacements (Å) from the strained lattice, by atom or point.
    fn displacements(&mut self) -> Result<Vec<V3>>;
    /// The cell's Fourier modes: their wave vectors k (Å⁻¹, one of each ±k pair, k ≠ 0) and
    /// the strained reference positions X they are phased on.
    fn modes(&self) -> (&[V3], &[V3]);
    /// The blow-up guard's diagnosis, if it trips on the present state.
    fn guard(&mut self) -> Result<Option<String>>;
}

/// Amplitude (Å) of the seeded perturbation: far below anything nonlinear, far above the
/// round-off of positions of a few hundred Å (1e-13 Å).
pub const SEED: f64 = 1e-9;

/// A deterministic pseudo-random perturbation, uniform in ±`amplitude` per component on the
/// first `dim` axes (splitmix64), its mean taken out: every mode of the cell is seeded.
pub fn seed(n: usize, dim: usize, amplitude: f64) -> Vec<V3> {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut u: Vec<V3> = (0..n).map(|_| [0, 1, 2].map(|k| if k < dim { amplitude * next() } else { 0.0 })).collect();
    for k in 0..dim {
        let mean = u.iter().map(|x| x[k]).sum::<f64>() / n as f64;
        u.iter_mut().for_each(|x| x[k] -= mean);
    }
    u
}

/// Steps of one trial of a time step, sampled every `SAMPLE` steps.
pub const TRIAL_STEPS: u64 = 400;
const SAMPLE: u64 = 4;

/// Whether `dt` is stable: the kinetic energy's envelope (its largest sample) over the second
/// half of [`TRIAL_STEPS`] stays within ten times that over the first half. Just above the limit
/// Verlet's top mode grows by 1 + √(8ε) per step (ε the relative excess), so the test resolves
/// ε ≈ (ln 10/200)²/8 ≈ 2e-5; below it the envelope is periodic and the ratio near 1, however
/// large the energy error of a step close to the limit. A run whose energy grows a million-fold
/// is stopped there (its amplitude still 1e-6 Å), and a blow-up counts as unstable.
pub fn step_is_stable(probe: &mut dyn Probe, dt: f64) -> Result<bool> {
    let (n, dim) = probe.size();
    probe.reset(dt, &seed(n, dim, SEED))?;
    let (mut first, mut second, mut start) = (0.0f64, 0.0f64, None);
    for k in 1..=TRIAL_STEPS / SAMPLE {
        if probe.advance(SAMPLE).is_err() {
            return Ok(false);
        }
        let e = probe.kinetic_energy()?;
        let e1 = *start.get_or_insert(e);
        if !e.is_finite() || e > 1e6 * e1 {
            return Ok(false);
        }
        if k * SAMPLE <= TRIAL_STEPS / 2 {
            first = first.max(e);
        } else {
            second = second.max(e);
        }
    }
    Ok(second <= 10.0 * first)
}

/// The largest stable step, bracketed and bisected.
#[derive(Debug, Clone)]
pub struct StepLimit {
    /// The largest step found stable and the smallest found unstable (ps).
    pub stable: f64,
    pub unstable: f64,
    /// What the guard says of a run at the unstable step.
    pub diagnosis: String,
}

/// The largest stable step of `probe`, from a bracket around `guess` (widened until it holds)
/// bisected to a relative width of 1e-4.
pub fn largest_stable_step(probe: &mut dyn Probe, guess: f64) -> Result<StepLimit> {
    let (mut lo, mut hi) = (0.5 * guess, 1.5 * guess);
    while !step_is_stable(probe, lo)? {
        lo *= 0.5;
        anyhow::ensure!(lo > 1e-6 * guess, "no stable step found down to {lo:e} ps");
    }
    while step_is_stable(probe, hi)? {
        hi *= 2.0;
        anyhow::ensure!(hi < 1e3 * guess, "no unstable step found up to {hi:e} ps");
    }
    while hi - lo > 1e-4 * lo {
        let mid = 0.5 * (lo + hi);
        if step_is_stable(probe, mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (n, dim) = probe.size();
    probe.reset(hi, &seed(n, dim, SEED))?;
    let diagnosis = run_to_guard(probe, 100 * TRIAL_STEPS, SAMPLE, hi)?;
    Ok(StepLimit { stable: lo, unstable: hi, diagnosis })
}

/// Runs `probe` in chunks of `chunk` steps until the guard trips (its diagnosis) or `steps` have
/// passed (saying so, with the perturbation then).
fn run_to_guard(probe: &mut dyn Probe, steps: u64, chunk: u64, dt: f64) -> Result<String> {
    let mut done = 0;
    while done < steps {
        if let Err(e) = probe.advance(chunk) {
            return Ok(format!("{e:#}"));
        }
        done += chunk;
        if let Some(d) = probe.guard()? {
            return Ok(d);
        }
    }
    let (_, dim) = probe.size();
    Ok(format!("the guard did not trip within {:.4} ps (RMS perturbation {:.3e} Å)", steps as f64 * dt, rms(&probe.displacements()?, dim)))
}

/// The RMS perturbation above which the growth is fitted (times its seeded value) and the one
/// that ends the fit (Å): from 3e-8 to 1e-4 Å, eight e-folds, all linear (a zone-edge amplitude
/// of 1e-4 Å changes a bond's strain by 7e-5, against 6e-4 between the map's closest strain and
/// the chain's ε_c).
const GROWN: f64 = 30.0;
const CAP: f64 = 1e-4;

/// A measured growth rate under a held strain.
#[derive(Debug, Clone)]
pub struct Growth {
    /// The largest growth rate (ps⁻¹) among the cell's Fourier modes, each fitted to ln |û(k)|
    /// over the growing part of the run; or, if the perturbation never grew GROWN-fold, the
    /// slope of ln RMS u over the run's second half (≈ 0).
    pub rate: f64,
    /// The wave vector of the fastest mode (Å⁻¹; zero for a stable run).
    pub k: V3,
    /// Whether the perturbation grew GROWN-fold.
    pub unstable: bool,
    /// (t, RMS perturbation) samples.
    pub series: Vec<(f64, f64)>,
    /// The guard's diagnosis of the unstable run continued for `guard_time`.
    pub diagnosis: Option<String>,
}

/// Seeds `probe` at step `dt`, samples its perturbation every `every` steps for `duration` ps
/// (or until its RMS reaches `CAP`), fits the growth rate of every Fourier mode of the cell
/// and keeps the fastest, and continues an unstable run for up to `guard_time` ps for the
/// guard's diagnosis. Fitting modes, not the RMS: where many modes grow at nearly the top rate
/// (the chain's zone edge, where γ(k) ∝ |sin(ka/2)| is flat), the RMS's slope lags the top
/// rate by ~1/(4t), 1.6 % in LAMMPS's chain.
pub fn growth_rate(probe: &mut dyn Probe, dt: f64, every: u64, duration: f64, guard_time: f64) -> Result<Growth> {
    let (n, dim) = probe.size();
    probe.reset(dt, &seed(n, dim, SEED))?;
    let u = probe.displacements()?;
    let u0 = rms(&u, dim);
    let mut series = vec![(0.0, u0)];
    let mut spectra = vec![amplitudes(probe.modes(), &u, dim)];
    let samples = (duration / (dt * every as f64)).round() as u64;
    for k in 1..=samples {
        probe.advance(every)?;
        let u = probe.displacements()?;
        let r = rms(&u, dim);
        series.push((k as f64 * every as f64 * dt, r));
        spectra.push(amplitudes(probe.modes(), &u, dim));
        if r > CAP {
            break;
        }
    }
    let window: Vec<usize> = (0..series.len()).filter(|&i| series[i].1 > GROWN * u0 && series[i].1 <= CAP).collect();
    let unstable = window.len() >= 4;
    let (rate, k) = if unstable {
        // Only modes that grew: a stable mode's |û| oscillates below its start, and the log of
        // an oscillation has slopes of any size.
        let last = window[window.len() - 1];
        let grew = |m: &usize| spectra[last][*m] > GROWN * spectra[0][*m];
        let fits = (0..spectra[0].len())
            .filter(grew)
            .map(|m| (slope(&window.iter().map(|&i| (series[i].0, spectra[i][m].ln())).collect::<Vec<_>>()), m));
        let (rate, m) = fits.fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
        (rate, probe.modes().0[m])
    } else {
        let half: Vec<(f64, f64)> = series[series.len() / 2..].iter().map(|p| (p.0, p.1.ln())).collect();
        (slope(&half), [0.0; 3])
    };
    let diagnosis = if unstable {
        let steps = (guard_time / dt).round() as u64;
        Some(run_to_guard(probe, steps, every.max(10), dt)?)
    } else {
        None
    };
    Ok(Growth { rate, k, unstable, series, diagnosis })
}

/// RMS of displacements `u` on the first `dim` axes, their mean taken out.
pub fn rms(u: &[V3], dim: usize) -> f64 {
    let n = u.len() as f64;
    let mut total = 0.0;
    for k in 0..dim {
        let mean = u.iter().map(|x| x[k]).sum::<f64>() / n;
        total += u.iter().map(|x| (x[k] - mean).powi(2)).sum::<f64>();
    }
    (total / n).sqrt()
}

/// |û(k)| = |Σ_n u_n e^{−ik·X_n}| / N (all `dim` components) for each mode of `(k, X)`.
pub fn amplitudes((ks, x): (&[V3], &[V3]), u: &[V3], dim: usize) -> Vec<f64> {
    ks.iter()
        .map(|k| {
            let mut sum = [[0.0f64; 2]; 3];
            for (xn, un) in x.iter().zip(u) {
                let (s, c) = (k[0] * xn[0] + k[1] * xn[1] + k[2] * xn[2]).sin_cos();
                for d in 0..dim {
                    sum[d][0] += un[d] * c;
                    sum[d][1] -= un[d] * s;
                }
            }
            sum.iter().map(|z| z[0] * z[0] + z[1] * z[1]).sum::<f64>().sqrt() / x.len() as f64
        })
        .collect()
}
