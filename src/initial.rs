//! Initial displacements and velocities of a scene's sites.

use crate::lattice::norm;
use crate::material::PairPotential;
use crate::scene::{Geometry, InitialCondition, Layout, Scene};
use crate::units::FTM2V;

/// Eqs. (32)/(33): A e^{−r²/2σ²}(1 + b cos 2πr/H) for r ≤ L_c, else 0.
pub fn pulse_profile(r: f64, amplitude: f64, sigma: f64, modulation: f64, wavelength: f64, cutoff: f64) -> f64 {
    if r > cutoff {
        return 0.0;
    }
    amplitude * (-r * r / (2.0 * sigma * sigma)).exp() * (1.0 + modulation * (2.0 * std::f64::consts::PI * r / wavelength).cos())
}

/// Angular frequency ω(k) of longitudinal waves of a pair-potential chain at spacing a0:
/// ω² = (2/m) Σ_n φ''(n a0)(1 − cos(n k a0)) (force constants in eV/Å², m in g/mol).
pub fn chain_omega(pot: &dyn PairPotential, a0: f64, mass: f64, k: f64) -> f64 {
    let nmax = (pot.cutoff() / a0).ceil() as usize;
    let s: f64 = (1..=nmax).map(|n| pot.d2(n as f64 * a0) * (1.0 - (n as f64 * k * a0).cos())).sum();
    (2.0 * s * FTM2V / mass).sqrt()
}

/// Angular frequency ω(k) of longitudinal plane waves u ∥ k ∥ axis `axis` of a pair-potential
/// Bravais lattice: m ω² = Σ_R (1 − cos k R_axis) [φ''(|R|) R̂_axis² + φ'(|R|)/|R| (1 − R̂_axis²)]
/// over every bond R within the cutoff (the dynamical matrix's axis–axis entry, an eigenvalue
/// along the triangular lattice's x and y, both mirror lines).
pub fn lattice_omega(lattice: &crate::lattice::Lattice, pot: &dyn PairPotential, mass: f64, axis: usize, k: f64) -> f64 {
    let s: f64 = lattice
        .bonds(pot.cutoff())
        .iter()
        .map(|r| {
            let len = norm(*r);
            let c2 = (r[axis] / len).powi(2);
            (1.0 - (k * r[axis]).cos()) * (pot.d2(len) * c2 + pot.d1(len) / len * (1.0 - c2))
        })
        .sum();
    (s * FTM2V / mass).sqrt()
}

/// Long-wave speed of the chain, a0 √(Σ_n n² φ''(n a0)/m) (for nearest neighbours
/// a0 √(φ''(a0)/m)), in Å/ps.
pub fn chain_wave_speed(pot: &dyn PairPotential, a0: f64, mass: f64) -> f64 {
    let nmax = (pot.cutoff() / a0).ceil() as usize;
    let s: f64 = (1..=nmax).map(|n| (n * n) as f64 * pot.d2(n as f64 * a0)).sum();
    a0 * (s * FTM2V / mass).sqrt()
}

/// [`initial_state`], refused when it moves no site at all (a pulse centred outside the
/// domain, or a cutoff below the nearest site's distance): every figure of a run is relative to
/// E(0), which would be 0.
pub fn checked_initial_state(scene: &Scene, geometry: &Geometry) -> Result<State, crate::error::InputError> {
    let (u, v) = initial_state(scene, geometry);
    if u.iter().chain(&v).all(|x| x.iter().all(|&c| c == 0.0)) {
        return Err(crate::error::InputError(
            "scene: `initial`: the initial condition displaces no site of the domain (its centre, width or cutoff puts it outside): a run of it carries no energy, and every figure is relative to E(0)".into(),
        ));
    }
    Ok((u, v))
}

/// The centre of a Gaussian pulse: `center` if the scene gives one, else the free left end of
/// a one-sided chain or the centre of A.
pub fn pulse_centre(scene: &Scene, geometry: &Geometry, center: Option<&[f64]>) -> [f64; 3] {
    match center {
        Some(c) => [0, 1, 2].map(|d| c.get(d).copied().unwrap_or(0.0)),
        None if scene.layout() == Layout::OneSided => [0.0; 3],
        None => geometry.atomistic_centre(),
    }
}

/// ω(k) and the group velocity dω/dk (central difference) of the scene's chain at wavenumber
/// `k`, or of a strip's longitudinal waves along its normal ([`lattice_omega`]): a
/// wavepacket's carrier and speed (the scene is validated to have an analytic potential).
pub fn packet_frequency(scene: &Scene, k: f64) -> (f64, f64) {
    let pot = scene.material.analytic.expect("validated: a wavepacket has an analytic potential").build();
    let (a0, m) = (scene.lattice.a0, scene.mass());
    let lattice = crate::lattice::Lattice::new(scene.lattice.kind, a0);
    let omega = |k: f64| match lattice.dim() {
        1 => chain_omega(pot.as_ref(), a0, m, k),
        _ => lattice_omega(&lattice, pot.as_ref(), m, scene.normal_axis(), k),
    };
    let dk = 1e-6 * k;
    let vg = (omega(k + dk) - omega(k - dk)) / (2.0 * dk);
    (omega(k), vg)
}

/// Displacements and velocities of a scene's sites.
pub type State = (Vec<[f64; 3]>, Vec<[f64; 3]>);

/// Displacement and velocity of every site of `geometry` at t = 0.
pub fn initial_state(scene: &Scene, geometry: &Geometry) -> State {
    let n = geometry.sites.len();
    let mut u = vec![[0.0; 3]; n];
    let mut v = vec![[0.0; 3]; n];
    match &scene.initial {
        InitialCondition::GaussianPulse { amplitude, sigma, modulation, wavelength, cutoff, center } => {
            let c = pulse_centre(scene, geometry, center.as_deref());
            for (s, ui) in geometry.sites.iter().zip(&mut u) {
                let rel = [0, 1, 2].map(|d| s.x[d] - c[d]);
                let r = norm(rel);
                let mag = pulse_profile(r, *amplitude, *sigma, *modulation, *wavelength, *cutoff);
                if geometry.lattice.dim() == 1 {
                    ui[0] = mag;
                } else if r > 0.0 {
                    *ui = rel.map(|x| mag * x / r);
                }
            }
        }
        InitialCondition::Wavepacket { amplitude, width, center, wavenumber } => {
            let (k, (omega, vg)) = (*wavenumber, packet_frequency(scene, *wavenumber));
            // u(x, t) = A e(x − x₀ − v_g t) cos(k(x − x₀) − ω t): its time derivative at t = 0;
            // in a strip x is the normal axis and u longitudinal (a plane packet).
            let d = scene.normal_axis();
            for ((s, ui), vi) in geometry.sites.iter().zip(&mut u).zip(&mut v) {
                let xi = s.x[d] - center;
                let env = amplitude * (-xi * xi / (2.0 * width * width)).exp();
                ui[d] = env * (k * xi).cos();
                vi[d] = env * (omega * (k * xi).sin() + vg * xi / (width * width) * (k * xi).cos());
            }
        }
    }
    (u, v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Morse;

    #[test]
    fn nearest_neighbour_chain_dispersion_is_the_textbook_one() {
        // ω = 2 √(φ''/m) |sin(k a0 / 2)| for nearest neighbours.
        let m = Morse { d: 0.0965, a: 2.71, r0: 2.878, cutoff: 4.317 };
        let (a0, mass) = (2.878, 26.98);
        let w0 = (m.d2(a0) * FTM2V / mass).sqrt();
        for ka in [0.1, 1.0, 2.5] {
            let k = ka / a0;
            let expect = 2.0 * w0 * (ka / 2.0).sin();
            assert!((chain_omega(&m, a0, mass, k) - expect).abs() < 1e-12 * expect);
        }
        // The design's 64.8 Å/ps.
        let c = chain_wave_speed(&m, a0, mass);
        assert!((c - 64.8).abs() < 0.05, "{c}");
    }
}
