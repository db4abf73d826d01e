//! The Cauchy–Born PD engine against analytic results.
//!
//! Linearised 1-D correspondence chain, spacing h, horizon m h, ω = 1, stabilisation G:
//! F − 1 = Σ_n n (u_{α+n} − u_{α−n}) / (2h Σ n²), so for u = e^{ikαh}, F − 1 = i g/h with
//! g(k) = Σ_n n sin(nkh) / Σ_n n², and the non-affine bond part is ζ_n = e^{inkh} − 1 − i g n.
//! The energy per point then gives  ρ ω² = (E/h²) [g² + G Σ_n |ζ_n|² / Σ_n n²]  (E = C_1111,
//! ρ = mass per length). For m = 1 and G = 1 this is 4 sin²(kh/2): the local Cauchy–Born chain
//! (sin² x + 4 sin⁴(x/2) = 4 sin²(x/2)).

use peribridge::lattice::{Lattice, LatticeKind};
use peribridge::material::Morse;
use peribridge::peridynamics::grid::simple_cubic;
use peribridge::peridynamics::{guard, max_frequency, verlet_step, CauchyBorn, Influence, PdBody, PdOptions};

const A0: f64 = 2.878;
const MASS: f64 = 26.98;
const CELL: usize = 5;
const EV_A_AMU: f64 = 9648.533;

fn morse() -> Morse {
    Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 4.317 }
}

fn h() -> f64 {
    CELL as f64 * A0
}

/// E/ρ of the chain in Å²/ps²: E = φ''(a0) a0, ρ = m/a0.
fn c2() -> f64 {
    2.0 * 0.0965 * 2.71 * 2.71 * A0 * A0 / MASS * EV_A_AMU
}

fn chain(n: usize, horizon: usize, g: f64, periodic: bool) -> PdBody {
    let lattice = Lattice::new(LatticeKind::Chain, A0);
    let x = (0..n).map(|i| [i as f64 * h(), 0.0, 0.0]).collect();
    let opts = PdOptions {
        horizon: horizon as f64 * h(),
        influence: Influence::Constant,
        stabilization: g,
        periodic: [if periodic { n as f64 * h() } else { 0.0 }, 0.0, 0.0],
    };
    let mut body =
        PdBody::new(1, x, vec![CELL as f64 * MASS; n], vec![h(); n], CauchyBorn::new(Box::new(morse()), &lattice), &opts).unwrap();
    body.compute_forces();
    body
}

fn analytic_omega(kh: f64, m: usize, g: f64) -> f64 {
    let s2: f64 = (1..=m).map(|n| (n * n) as f64).sum();
    let gk: f64 = (1..=m).map(|n| n as f64 * (n as f64 * kh).sin()).sum::<f64>() / s2;
    let zeta: f64 = (1..=m).map(|n| ((n as f64 * kh).cos() - 1.0).powi(2) + ((n as f64 * kh).sin() - gk * n as f64).powi(2)).sum();
    (c2() / (h() * h()) * (gk * gk + g * zeta / s2)).sqrt()
}

/// Frequency of the standing wave sin(kX) on a periodic chain, measured from the first zero of
/// its amplitude and corrected for velocity Verlet (cos ω̃Δt = 1 − (ωΔt)²/2).
fn measured_omega(body: &mut PdBody, j: usize, dt: f64) -> f64 {
    let k = 2.0 * std::f64::consts::PI * j as f64 / (body.len() as f64 * h());
    standing_wave_omega(body, k, dt)
}

/// ω of the standing longitudinal wave u_x = sin(kX) (see [`measured_omega`]).
fn standing_wave_omega(body: &mut PdBody, k: f64, dt: f64) -> f64 {
    let n = body.len();
    for a in 0..n {
        body.u[a] = [1e-6 * (k * body.x[a][0]).sin(), 0.0, 0.0];
        body.v[a] = [0.0; 3];
    }
    body.compute_forces();
    let amp = |b: &PdBody| b.u.iter().zip(&b.x).map(|(u, x)| u[0] * (k * x[0]).sin()).sum::<f64>();
    let mut prev = amp(body);
    for step in 1..2_000_000 {
        verlet_step(body, dt);
        let now = amp(body);
        if now <= 0.0 {
            let t = (step as f64 - 1.0 + prev / (prev - now)) * dt;
            let w_num = std::f64::consts::PI / (2.0 * t);
            return (2.0 * (1.0 - (w_num * dt).cos())).sqrt() / dt;
        }
        prev = now;
    }
    panic!("no zero crossing");
}

#[test]
fn dispersion_matches_the_discrete_operator() {
    // 64 periodic points: kh = 2π j / 64. dt = 1 fs: ω Δt ≤ 0.01, and the zero crossing is
    // interpolated to O(Δt²) ≈ 1e-5 relative.
    for (m, g) in [(1, 1.0), (3, 0.0), (3, 1.0)] {
        let mut body = chain(64, m, g, true);
        for j in [1, 4, 10, 20] {
            let kh = 2.0 * std::f64::consts::PI * j as f64 / 64.0;
            let w = measured_omega(&mut body, j, 0.001);
            let expect = analytic_omega(kh, m, g);
            assert!((w - expect).abs() < 0.01 * expect, "m={m} G={g} kh={kh:.3}: ω {w} vs analytic {expect}");
        }
    }
}

#[test]
fn long_waves_travel_at_the_md_chain_speed() {
    // 512 periodic points, kh = 2π/512: the operator's own dispersion, −(kh)² Σn⁴/(6 Σn²),
    // is below 2e-4 for m ≤ 3.
    let c_md = A0 * (2.0 * 0.0965 * 2.71 * 2.71 / MASS * EV_A_AMU).sqrt();
    for (m, g) in [(1, 1.0), (3, 0.0), (3, 1.0)] {
        let mut body = chain(512, m, g, true);
        let kh = 2.0 * std::f64::consts::PI / 512.0;
        let c = measured_omega(&mut body, 1, 0.004) / (kh / h());
        assert!((c - c_md).abs() < 0.005 * c_md, "m={m} G={g}: long-wave speed {c} vs a0 √(φ''/m) = {c_md}");
    }
}

#[test]
fn zigzag_is_a_zero_energy_mode_without_stabilisation_only() {
    for (g, stiff) in [(0.0, false), (1.0, true)] {
        let mut body = chain(32, 1, g, true);
        for a in 0..32 {
            body.u[a] = [if a % 2 == 0 { 1e-4 } else { -1e-4 }, 0.0, 0.0];
        }
        body.compute_forces();
        let work: f64 = body.force.iter().zip(&body.u).map(|(f, u)| f[0] * u[0]).sum();
        let fmax = body.force.iter().map(|f| f[0].abs()).fold(0.0, f64::max);
        if stiff {
            // Restoring, with the local chain's zone-edge frequency 2c/h.
            assert!(work < 0.0);
            let w = (fmax / 1e-4 / (CELL as f64 * MASS) * EV_A_AMU).sqrt();
            let expect = 2.0 * c2().sqrt() / h();
            assert!((w - expect).abs() < 1e-6 * expect, "zig-zag ω {w} vs {expect}");
        } else {
            assert!(fmax < 1e-18, "F = I for the zig-zag: no restoring force, got {fmax}");
        }
    }
}

#[test]
fn uniform_strain_gives_no_interior_force_and_the_cauchy_born_stress() {
    // A free 2-D triangular super-lattice (3 a0 spacing) under a uniform strain.
    let lat = Lattice::new(LatticeKind::Triangular, A0);
    let sup = Lattice::new(LatticeKind::Triangular, 3.0 * A0);
    let mut x = Vec::new();
    for j in 0..12 {
        for i in 0..12 {
            x.push(sup.position([i, j, 0]));
        }
    }
    let n = x.len();
    let vol = 9.0 * lat.site_volume();
    let opts = PdOptions { horizon: 2.0 * 3.0 * A0, influence: Influence::Gaussian, stabilization: 1.0, periodic: [0.0; 3] };
    let mut body = PdBody::new(2, x, vec![9.0 * MASS; n], vec![vol; n], CauchyBorn::new(Box::new(morse()), &lat), &opts).unwrap();
    let eps = [[0.003, 0.001, 0.0], [-0.002, 0.0015, 0.0], [0.0; 3]];
    for a in 0..n {
        let p = body.x[a];
        body.u[a] = [0, 1, 2].map(|i| eps[i][0] * p[0] + eps[i][1] * p[1]);
    }
    body.compute_forces();
    // F = N K⁻¹ is exact for a linear field at every point, edges included.
    for a in 0..n {
        let h = body.displacement_gradient(a);
        for i in 0..2 {
            for j in 0..2 {
                assert!((h[i][j] - eps[i][j]).abs() < 1e-15, "H at {a}: {h:?}");
            }
        }
    }
    // Interior: points whose neighbours' horizons are full too (2δ = 4 spacings from the
    // edge): near an edge a neighbour's truncated shape tensor K_β makes P K_β⁻¹ differ, the
    // correspondence model's surface effect.
    let scale = CauchyBorn::new(Box::new(morse()), &lat).stress(&eps).iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())) * vol * 3.0 * A0;
    let mut interior = 0;
    for j in 4..8 {
        for i in 4..8 {
            let f = body.force[j * 12 + i];
            let fmax = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(fmax <= 1e-10 * scale, "point ({i},{j}): force {f:?} (bond-force scale {scale:e})");
            interior += 1;
        }
    }
    assert_eq!(interior, 16);
}

/// Energy error of the pulse u = A e^{−x²/2σ²}(1 + b cos 2πx/H) on a free 250-point chain over
/// 10⁴ steps of `dt`.
fn energy_error(dt: f64, modulation: f64) -> (f64, f64) {
    let mut body = chain(250, 1, 1.0, false);
    for a in 0..250 {
        let x = body.x[a][0];
        let u = if x <= 800.0 {
            0.01 * (-x * x / 80000.0).exp() * (1.0 + modulation * (2.0 * std::f64::consts::PI * x / 100.0).cos())
        } else {
            0.0
        };
        body.u[a] = [u, 0.0, 0.0];
    }
    body.compute_forces();
    let e0 = body.potential_energy() + body.kinetic_energy();
    let (mut worst, mut pmax) = (0.0f64, 0.0f64);
    let steps = (0.006 * 1e4 / dt).round() as usize;
    let every = steps / 1000;
    for s in 1..=steps {
        verlet_step(&mut body, dt);
        if s % every == 0 {
            let e = body.potential_energy() + body.kinetic_energy();
            worst = worst.max(((e - e0) / e0).abs());
            let scale: f64 = body.mass.iter().zip(&body.v).map(|(m, v)| m * v[0].abs()).sum();
            pmax = pmax.max(body.momentum()[0].abs() / scale);
        }
    }
    (worst, pmax)
}

#[test]
fn energy_error_falls_as_dt_squared_and_momentum_is_conserved() {
    // A long-wave Gaussian (b = 0): ω ≈ c/σ, so Verlet's (ωΔt)²/8 is ~1e-7 at Δt_m = 6 fs.
    let errors: Vec<(f64, f64)> = [0.006, 0.003, 0.0015].iter().map(|&dt| energy_error(dt, 0.0)).collect();
    eprintln!("energy errors over 60 ps at Δt = 6, 3, 1.5 fs: {errors:?}");
    eprintln!("with the paper's modulation b = 0.08 at Δt = 6 fs: {:?}", energy_error(0.006, 0.08));
    assert!(errors[0].0 < 1e-5, "{errors:?}");
    for w in errors.windows(2) {
        let ratio = w[0].0 / w[1].0;
        assert!((3.5..4.5).contains(&ratio), "ratio {ratio}: {errors:?}");
    }
    // Σ M v: the gathered force is antisymmetric pair by pair, so momentum is conserved to
    // round-off (relative to Σ M |v|).
    assert!(errors.iter().all(|e| e.1 < 1e-12), "{errors:?}");
}

#[test]
fn stable_step_from_the_operator_and_blow_up_detected() {
    // Periodic: power iteration finds the analytic zone-edge frequency 2c/h (m = 1, G = 1).
    let mut periodic = chain(64, 1, 1.0, true);
    let w = max_frequency(&mut periodic, 500);
    let expect = 2.0 * c2().sqrt() / h();
    assert!((w - expect).abs() < 1e-3 * expect, "ω_max {w} vs {expect}");
    // Free ends: run at 0.9 and 1.2 × the computed limit 2/ω_max.
    let mut free = chain(100, 3, 1.0, false);
    let dt_max = 2.0 / max_frequency(&mut free, 2000);
    eprintln!("free 100-point chain, horizon 3h, G = 1: stable Δt < {dt_max:.4} ps (periodic m = 1: {:.4} ps)", 2.0 / w);
    for (factor, stable) in [(0.9, true), (1.2, false)] {
        let mut body = chain(100, 3, 1.0, false);
        for a in 0..100 {
            body.u[a] = [1e-5 * ((a * 37 % 11) as f64 - 5.0), 0.0, 0.0];
        }
        body.compute_forces();
        let mut outcome = Ok(());
        for step in 1..=20_000 {
            verlet_step(&mut body, factor * dt_max);
            if step % 10 == 0 {
                outcome = guard(&body, step, 0.5 * A0);
                if outcome.is_err() {
                    break;
                }
            }
        }
        match (stable, outcome) {
            (true, Ok(())) => {}
            (false, Err(e)) => {
                assert!(e.value.is_finite() || e.what == "v", "detected before NaN: {e}");
                assert!(e.to_string().contains("blew up at step"), "{e}");
            }
            (s, o) => panic!("factor {factor}: expected stable = {s}, got {o:?}"),
        }
    }
}

/// fcc with nearest-neighbour Morse bonds only (cutoff 1.2 a0, below the second shell at √2 a0).
fn fcc_nn() -> (Lattice, CauchyBorn) {
    let lat = Lattice::new(LatticeKind::Fcc, A0);
    let pot = Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 1.2 * A0 };
    let cb = CauchyBorn::new(Box::new(pot), &lat);
    (lat, cb)
}

#[test]
fn simple_cubic_body_of_fcc_carries_the_analytic_longitudinal_dispersion() {
    // fcc, nearest neighbours at the Morse minimum: C11 = (1/2Ω₀) Σ φ'' R_x⁴/R² = √2 φ''/a0
    // (8 of the 12 bonds have R_x² = a0²/2), ρ = m √2 / a0³, so c_L = a0 √(φ''/m) as in the chain.
    // A simple-cubic grid of spacing h = 2 a_c (32 atoms per point), horizon h, ω = 1: for
    // u_x = e^{ikX}, H_xx = i sin(kh)/h and only the ±x bonds carry z = cos kh − 1, while
    // tr K = 6 h² V (three times the chain's), so ρ ω² = (C11/h²)[sin² kh + (G/3)(1 − cos kh)²].
    let (lat, cb) = fcc_nn();
    let phi2 = 2.0 * 0.0965 * 2.71 * 2.71;
    let c11 = 2f64.sqrt() * phi2 / A0;
    let rho = MASS / lat.site_volume();
    assert!((lat.site_volume() - A0.powi(3) / 2f64.sqrt()).abs() < 1e-9);
    let hs = 2.0 * 2f64.sqrt() * A0;
    let (nx, g) = (48usize, 1.0);
    let x = simple_cubic([nx, 3, 3], hs);
    let n = x.len();
    let v = hs.powi(3);
    let opts = PdOptions { horizon: hs, influence: Influence::Constant, stabilization: g, periodic: [nx as f64 * hs, 3.0 * hs, 3.0 * hs] };
    let mut body = PdBody::new(3, x, vec![rho * v; n], vec![v; n], cb, &opts).unwrap();
    assert!((0..n).all(|a| body.neighbours(a) == 6));
    for j in [1usize, 4, 8, 15] {
        let kh = 2.0 * std::f64::consts::PI * j as f64 / nx as f64;
        let w = standing_wave_omega(&mut body, kh / hs, 0.001);
        let expect = (c11 / rho * EV_A_AMU / (hs * hs) * (kh.sin().powi(2) + g / 3.0 * (1.0 - kh.cos()).powi(2))).sqrt();
        assert!((w - expect).abs() < 0.01 * expect, "kh = {kh:.3}: ω {w} vs analytic {expect}");
        if j == 1 {
            let c = w / (kh / hs);
            let c_l = A0 * (phi2 / MASS * EV_A_AMU).sqrt();
            assert!((c - c_l).abs() < 0.005 * c_l, "3-D long-wave speed {c} vs a0 √(φ''/m) = {c_l}");
        }
    }
}

#[test]
fn simple_cubic_patch_test() {
    // A free 10³ cube, horizon 2h, Gaussian influence, a general uniform strain: F is exact at
    // every point, and points 2δ from every face feel no force (as in the 2-D test).
    let (_, cb) = fcc_nn();
    let hs = 2.0 * 2f64.sqrt() * A0;
    let x = simple_cubic([10, 10, 10], hs);
    let n = x.len();
    let v = hs.powi(3);
    let opts = PdOptions { horizon: 2.0 * hs, influence: Influence::Gaussian, stabilization: 1.0, periodic: [0.0; 3] };
    let eps = [[0.002, 0.001, -0.0005], [-0.001, 0.0015, 0.0007], [0.0003, -0.0008, -0.001]];
    let scale = cb.stress(&eps).iter().flatten().fold(0.0f64, |m, s| m.max(s.abs())) * v * hs;
    let mut body = PdBody::new(3, x, vec![1.0; n], vec![v; n], cb, &opts).unwrap();
    for a in 0..n {
        let p = body.x[a];
        body.u[a] = [0, 1, 2].map(|i| (0..3).map(|j| eps[i][j] * p[j]).sum());
    }
    body.compute_forces();
    for a in 0..n {
        let h = body.displacement_gradient(a);
        assert!((0..9).all(|q| (h[q / 3][q % 3] - eps[q / 3][q % 3]).abs() < 1e-15), "H at {a}: {h:?}");
    }
    let mut interior = 0;
    for a in 0..n {
        let idx = [a % 10, (a / 10) % 10, a / 100];
        if idx.iter().all(|&i| (4..6).contains(&i)) {
            let f = body.force[a];
            assert!(f.iter().all(|c| c.abs() <= 1e-10 * scale), "point {idx:?}: force {f:?} (bond-force scale {scale:e})");
            interior += 1;
        }
    }
    assert_eq!(interior, 8);
}

#[test]
fn g_four_thirds_cancels_the_leading_dispersion_error() {
    // ρω²h²/E = sin² x + G (1 − cos x)² = x² + x⁴ (G/4 − 1/3) + O(x⁶): G = 4/3 makes the h-horizon
    // chain dispersion-free to fourth order. At kh = 0.88 (j = 9 of 64) the phase speed is then
    // within 0.5 % of c, where G = 1 is 3 % slow.
    let c = c2().sqrt();
    for (g, within) in [(4.0 / 3.0, true), (1.0, false)] {
        let mut body = chain(64, 1, g, true);
        let kh = 2.0 * std::f64::consts::PI * 9.0 / 64.0;
        let w = measured_omega(&mut body, 9, 0.001);
        let speed = w / (kh / h());
        eprintln!("G = {g:.4}: phase speed at kh = {kh:.3} is {:.4} c", speed / c);
        assert!((w - analytic_omega(kh, 1, g)).abs() < 0.01 * w);
        assert_eq!((speed - c).abs() < 0.005 * c, within, "G = {g}: {speed} vs {c}");
    }
}

/// A chain graded from spacing 2 a0 to h (`peridynamics.grading` = [2, 2.5, 3, 4], then h),
/// with Voronoi masses and volumes (a whole cell at the far end) and δ_α the larger of α's two
/// spacings, as a coupled run
/// builds it; its energy weights from `chain_end_weights`.
fn graded_chain(g: f64) -> PdBody {
    let lattice = Lattice::new(LatticeKind::Chain, A0);
    let spacings: Vec<f64> = [2.0, 2.5, 3.0, 4.0].into_iter().chain(std::iter::repeat_n(CELL as f64, 30)).collect();
    let mut at = vec![spacings[0] / 2.0];
    for s in &spacings {
        at.push(at[at.len() - 1] + s);
    }
    let n = at.len();
    let gap = |i: usize| if i < spacings.len() { spacings[i] } else { CELL as f64 };
    let length: Vec<f64> = (0..n).map(|i| if i == 0 { spacings[0] } else { (spacings[i - 1] + gap(i)) / 2.0 }).collect();
    let horizons: Vec<f64> = (0..n).map(|i| A0 * gap(i).max(if i == 0 { 0.0 } else { spacings[i - 1] })).collect();
    let opts = PdOptions { horizon: h(), influence: Influence::Constant, stabilization: g, periodic: [0.0; 3] };
    let x = at.iter().map(|q| [q * A0, 0.0, 0.0]).collect();
    let mass = length.iter().map(|l| l * MASS).collect();
    let volume = length.iter().map(|l| l * A0).collect();
    let mut body = PdBody::with_horizons(1, x, mass, volume, CauchyBorn::new(Box::new(morse()), &lattice), &opts, &horizons).unwrap();
    for (a, w) in body.chain_end_weights().unwrap() {
        body.set_energy_weight(a, w);
    }
    body
}

/// The end weights: ½ on the end point of a uniform chain (the coupled run's interface point,
/// docs/design.md section 2), and on a graded chain those that keep the patch test — under u = ε X every point
/// but the end (which the interface bond's tension P balances) and the free far end feels no
/// force (≤ 1e-10 P), at G = 1 and 4/3 — and that make it, at G = 1, the local chain of springs
/// E/s between neighbours s apart: its energy for a random small displacement (the free far
/// end's last two points at rest) is Σ ½ (E/s)(Δu)² to 1e-6 (E = φ''(a0) a0, the analytic
/// modulus).
#[test]
fn a_graded_chain_with_its_end_weights_passes_the_patch_test_and_is_the_local_chain() {
    let uniform = chain(40, 1, 1.0, false).chain_end_weights().unwrap();
    assert!(uniform.len() == 1 && uniform[0].0 == 0 && (uniform[0].1 - 0.5).abs() < 1e-15, "{uniform:?}");
    let eps = 1e-2;
    let tension = morse_tension(eps);
    for g in [1.0, 4.0 / 3.0] {
        let mut body = graded_chain(g);
        let n = body.len();
        eprintln!("G = {g}: end weights {:?}", body.chain_end_weights().map(|w| w.len()));
        body.u = body.x.iter().map(|x| [eps * x[0], 0.0, 0.0]).collect();
        body.compute_forces();
        assert!((body.force[0][0] - tension).abs() <= 1e-10 * tension, "end point: {} against P = {tension}", body.force[0][0]);
        let worst = (1..n - 2).map(|a| body.force[a][0].abs()).fold(0.0, f64::max);
        eprintln!(
            "G = {g}: graded chain under ε = 1 %: end point {:.6e} (P = {tension:.6e}), largest other {worst:.2e} eV/Å",
            body.force[0][0]
        );
        assert!(worst <= 1e-10 * tension, "largest interior force {worst:e}");
    }
    let body = graded_chain(1.0);
    let k = 2.0 * 0.0965 * 2.71 * 2.71 * A0;
    let mut seed = 12345u64;
    let u: Vec<[f64; 3]> = (0..body.len())
        .map(|_| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            [1e-6 * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5), 0.0, 0.0]
        })
        .collect();
    // The free far end is the correspondence model's surface (its last point counts its one
    // bond fully: 1.5 P and −0.5 P under strain); it stays still.
    let mut u = u;
    let n = u.len();
    u[n - 2] = [0.0; 3];
    u[n - 1] = [0.0; 3];
    let springs: f64 = (0..body.len() - 1).map(|a| 0.5 * k / (body.x[a + 1][0] - body.x[a][0]) * (u[a + 1][0] - u[a][0]).powi(2)).sum();
    let energy = body.potential_energy_at(&u);
    eprintln!("G = 1: graded chain energy {energy:.9e} eV, springs E/s {springs:.9e} eV");
    assert!((energy / springs - 1.0).abs() < 1e-6, "{energy} against {springs}");
}

/// φ'(a0 (1 + ε)) of the Morse chain: the tension of a uniform strain ε.
fn morse_tension(eps: f64) -> f64 {
    let e = (-2.71 * A0 * eps).exp();
    2.0 * 0.0965 * 2.71 * (e - e * e)
}
