//! Diagnostics of a run: region energies (half-bond split, relative to the perfect lattice),
//! coarse-grained displacements on the PD cells, and the wave speed (docs/design.md section 4).

use crate::initial::chain_wave_speed;
use crate::output::report::EnergySample;
use crate::output::summary::{ByTime, Metrics, Residuals};
use crate::scene::{Geometry, InitialCondition, Region, Scene};
use crate::tensor::V3;

pub use crate::scene::MAX_DISPLACEMENT;

/// Stops a run whose atoms are not finite or have moved beyond physical bounds: `x`, `v` are
/// LAMMPS's arrays (by id) of the atoms at `sites`.
pub fn guard_atoms(step: u64, geometry: &Geometry, sites: &[usize], x: &[f64], v: &[f64]) -> anyhow::Result<()> {
    match runaway_atom(geometry, sites, x, v) {
        Some(atom) => anyhow::bail!("blow-up at MD step {step}: {atom}"),
        None => Ok(()),
    }
}

/// The first atom that is not finite or has moved beyond its site's
/// [`Geometry::displacement_bound_at`], described by its id, region, reference position,
/// displacement and velocity.
pub fn runaway_atom(geometry: &Geometry, sites: &[usize], x: &[f64], v: &[f64]) -> Option<String> {
    let place = |k: usize| {
        let s = &geometry.sites[sites[k]];
        (s.x, format!("{:?} region, ", s.region), geometry.displacement_bound_at(s.x))
    };
    runaway_among(sites.len(), place, x, v)
}

/// The first of `n` atoms (LAMMPS's arrays `x`, `v` by id) that is not finite or has moved
/// more than its bound (Å) from its reference position: `place(k)` gives atom k's reference
/// position, where it is (a region, or nothing for a periodic cell) for the diagnosis, and its
/// bound.
pub fn runaway_among(n: usize, place: impl Fn(usize) -> ([f64; 3], String, f64), x: &[f64], v: &[f64]) -> Option<String> {
    (0..n).find_map(|k| {
        let (reference, region, bound) = place(k);
        let (xi, vi) = (&x[3 * k..3 * k + 3], &v[3 * k..3 * k + 3]);
        let u = [xi[0] - reference[0], xi[1] - reference[1], xi[2] - reference[2]];
        let bad = u.iter().any(|c| !c.is_finite() || c.abs() > bound) || vi.iter().any(|c| !c.is_finite());
        bad.then(|| {
            format!(
                "atom {} ({region}reference x = {reference:?}) has u = {u:?} Å, v = {vi:?} Å/ps (accepted: finite, |u| ≤ {bound:.3} Å)",
                k + 1,
            )
        })
    })
}

/// Sums per-site energies by region. `pe` and `pe_ref` are LAMMPS's per-atom energies
/// (pair energies split half and half between the two atoms of a bond) now and in the
/// perfect lattice.
pub fn region_energies(geometry: &Geometry, ke: &[f64], pe: &[f64], pe_ref: &[f64]) -> ([f64; 3], f64) {
    let (mut e, mut ke_a) = ([0.0; 3], 0.0);
    for (i, s) in geometry.sites.iter().enumerate() {
        e[s.region as usize] += ke[i] + (pe[i] - pe_ref[i]);
        if s.region == Region::Atomistic {
            ke_a += ke[i];
        }
    }
    (e, ke_a)
}

/// Mean displacement of the sites of each PD cell.
pub fn coarse_grain(geometry: &Geometry, u: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let mut sum = vec![[0.0; 3]; geometry.cell_centres.len()];
    let mut count = vec![0usize; sum.len()];
    for (s, ui) in geometry.sites.iter().zip(u) {
        for d in 0..3 {
            sum[s.cell][d] += ui[d];
        }
        count[s.cell] += 1;
    }
    sum.iter().zip(&count).map(|(s, &c)| s.map(|v| v / c.max(1) as f64)).collect()
}

/// Displacement-weighted centroid Σ X u / Σ u along x: for a pulse whose spectrum lies at
/// k a0 ≪ 1 it moves at the long-wave speed (the modulation's share of Σ u is e^{−(kσ)²/2}).
/// `points` are (X, u_x) pairs of equal-volume sites or points.
pub fn centroid_x(points: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (num, den) = points.fold((0.0, 0.0), |(n, d), (x, u)| (n + x * u, d + u));
    num / den
}

/// Least-squares slope of y against x.
pub fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + (p.0 - mx) * (p.1 - my), b + (p.0 - mx).powi(2)));
    sxy / sxx
}

/// Energy left in A at time `t` relative to the initial total: the residual energy ε_res.
pub fn residual_at(samples: &[EnergySample], t: f64) -> Option<f64> {
    let e0 = samples.first()?.total();
    let s = samples.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))?;
    Some(s.regions[Region::Atomistic as usize] / e0)
}

/// 2 KE_A / E(0) at time `t`: the residual in a gauge quadratic in the motion, ε_res's mean
/// over an oscillation for a harmonic lattice (the virial theorem), ≥ 0 for any potential
/// ([`EnergySample`]); `None` where the samples do not hold KE_A.
pub fn kinetic_residual_at(samples: &[EnergySample], t: f64) -> Option<f64> {
    let e0 = samples.first()?.total();
    let s = samples.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))?;
    Some(2.0 * s.kinetic_atomistic / e0).filter(|r| r.is_finite())
}

/// The residuals into a summary's metrics: ε_res (`residual_energy`) and 2 KE_A / E(0)
/// (`residual_kinetic_energy`) at the end of the run, and each at `output.residual_times`.
pub fn record_residuals(metrics: &mut Metrics, scene: &Scene, samples: &[EnergySample]) {
    let times = &scene.output.residual_times;
    metrics.residual_energy = residual_at(samples, scene.time.duration);
    metrics.residuals = Some(Residuals {
        residual_energy_at: ByTime::of(times, |t| residual_at(samples, t)),
        residual_kinetic_energy: kinetic_residual_at(samples, scene.time.duration),
        residual_kinetic_energy_at: ByTime::of(times, |t| kinetic_residual_at(samples, t)),
    });
}

/// The chain's wave speeds into a summary's metrics: measured from the displacement centroid
/// ([`wave_speed`]) and, for an analytic potential, the long-wave speed.
pub fn record_wave_speeds(metrics: &mut Metrics, scene: &Scene, centroid: &[(f64, f64)]) {
    metrics.wave_speed = wave_speed(scene, centroid);
    metrics.wave_speed_analytic = analytic_wave_speed(scene);
}

/// The chain's long-wave speed for the scene's analytic potential, if it has one (Å/ps).
fn analytic_wave_speed(scene: &Scene) -> Option<f64> {
    scene.material.analytic.map(|p| chain_wave_speed(p.build().as_ref(), scene.lattice.a0, scene.mass()))
}

/// Largest |E(t) − E(0)| / E(0) over the samples.
pub fn energy_drift(samples: &[EnergySample]) -> f64 {
    let e0 = samples.first().map_or(1.0, EnergySample::total);
    samples.iter().map(|s| ((s.total() - e0) / e0).abs()).fold(0.0, f64::max)
}

/// Wave speed from the slope of the displacement centroid (t, x̄) once the pulse has left the
/// free left end and before its front reaches the right one (needs a gaussian pulse on the
/// chain, starting at the left end).
pub fn wave_speed(scene: &Scene, centroid: &[(f64, f64)]) -> Option<f64> {
    let InitialCondition::GaussianPulse { cutoff, .. } = scene.initial else { return None };
    let c = analytic_wave_speed(scene)?;
    let length = scene.geometry().sites.last().map_or(0.0, |s| s.x[0]);
    let (t_lo, t_hi) = (1.1 * cutoff / c, 0.95 * (length - cutoff) / c);
    let t_lo = t_lo.max(0.5 * t_hi.min(scene.time.duration));
    let window: Vec<(f64, f64)> = centroid.iter().copied().filter(|p| p.0 >= t_lo && p.0 <= t_hi).collect();
    (window.len() >= 3).then(|| slope(&window))
}

/// The displacement gradient H that fits `u = ū + H (X − X̄)` best in least squares over the
/// `points` (reference position X, displacement u), in the first `dim` components: the strain
/// a loaded region's atoms carry. None for fewer points than make H determinate.
pub fn displacement_gradient(dim: usize, points: &[(V3, V3)]) -> Option<crate::tensor::M3> {
    let n = points.len() as f64;
    let mean = |f: &dyn Fn(&(V3, V3)) -> V3| -> V3 { points.iter().map(f).fold([0.0; 3], |s, v| std::array::from_fn(|d| s[d] + v[d] / n)) };
    let (xm, um) = (mean(&|p| p.0), mean(&|p| p.1));
    let (mut c, mut b) = (crate::tensor::ZERO, crate::tensor::ZERO);
    for (x, u) in points {
        let dx: V3 = std::array::from_fn(|d| if d < dim { x[d] - xm[d] } else { 0.0 });
        let du: V3 = std::array::from_fn(|d| if d < dim { u[d] - um[d] } else { 0.0 });
        crate::tensor::add_outer(&mut c, 1.0, dx, dx);
        crate::tensor::add_outer(&mut b, 1.0, du, dx);
    }
    let ci = crate::tensor::inverse(&c, dim)?;
    Some(crate::tensor::mat_mul(&b, &ci))
}

/// A's displacement gradient ([`displacement_gradient`]) from LAMMPS's positions `x` of
/// the atoms at `lmp_sites` (by id): what of a load reached the atoms.
pub fn atomistic_gradient(geometry: &Geometry, lmp_sites: &[usize], x: &[f64]) -> Option<Vec<Vec<f64>>> {
    let points: Vec<(V3, V3)> = lmp_sites
        .iter()
        .enumerate()
        .filter(|(_, &i)| geometry.sites[i].region == Region::Atomistic)
        .map(|(k, &i)| (geometry.sites[i].x, std::array::from_fn(|d| x[3 * k + d] - geometry.sites[i].x[d])))
        .collect();
    let dim = geometry.lattice.dim();
    displacement_gradient(dim, &points).map(|h| h[..dim].iter().map(|r| r[..dim].to_vec()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_line() {
        let pts: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 3.0 * i as f64 - 2.0)).collect();
        assert!((slope(&pts) - 3.0).abs() < 1e-12);
    }

    /// An affine field is fitted exactly: H back to round-off (1e-12 of |H|) from a shifted,
    /// unevenly spaced set of points, in 2-D and 3-D.
    #[test]
    fn the_fit_of_an_affine_field_is_its_gradient() {
        let h = [[2e-3, -1e-3, 5e-4], [7e-4, 3e-3, -2e-4], [1e-4, 4e-4, -1.5e-3]];
        for dim in [2, 3] {
            let points: Vec<(V3, V3)> = (0..40)
                .map(|k| {
                    let x: V3 = [k as f64 * 1.7, (k * k % 13) as f64 * 2.3, if dim == 3 { (k % 7) as f64 * 3.1 } else { 0.0 }];
                    let u: V3 = std::array::from_fn(|i| 0.05 + (0..dim).map(|j| h[i][j] * x[j]).sum::<f64>());
                    (x, if dim == 2 { [u[0], u[1], 0.0] } else { u })
                })
                .collect();
            let fit = displacement_gradient(dim, &points).unwrap();
            for i in 0..dim {
                for j in 0..dim {
                    assert!((fit[i][j] - h[i][j]).abs() < 1e-12 * 3e-3, "{dim}-D H[{i}][{j}]: {} vs {}", fit[i][j], h[i][j]);
                }
            }
        }
    }
}
