//! The 1-D T | M junction's reflection floor (docs/coupling.md, "The junction floor") against
//! an exact frequency-domain solution that the coupled code does not use: the harmonic fine
//! chain (mass m, springs K = φ''(a0), spacing a0) ending at T's last atom, the interface bond
//! as a spring K a0/d over its reference length d, and the coarse chain of PD points. With
//! G = 1, horizon h and the end point at half energy weight, the PD body is exactly the local
//! Cauchy–Born chain (docs/peridynamics.md): springs K a0/s between points s apart, lumped
//! masses m s / a0 (the Voronoi length of each point).

use std::path::Path;

use peribridge::scene::{FilterKind, Scene};

/// A complex number, enough for one Gaussian elimination.
#[derive(Clone, Copy, Debug)]
struct C(f64, f64);

impl C {
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn div(self, o: C) -> C {
        let d = o.0 * o.0 + o.1 * o.1;
        C((self.0 * o.0 + self.1 * o.1) / d, (self.1 * o.0 - self.0 * o.1) / d)
    }
    fn expi(x: f64) -> C {
        C(x.cos(), x.sin())
    }
    fn norm2(self) -> f64 {
        self.0 * self.0 + self.1 * self.1
    }
}

/// Solves A x = b by Gaussian elimination with partial pivoting.
fn solve(mut a: Vec<Vec<C>>, mut b: Vec<C>) -> Vec<C> {
    let n = b.len();
    for col in 0..n {
        let p = (col..n).max_by(|&i, &j| a[i][col].norm2().total_cmp(&a[j][col].norm2())).unwrap();
        a.swap(col, p);
        b.swap(col, p);
        let (top, rest) = a.split_at_mut(col + 1);
        let pivot = &top[col];
        for (r, row) in rest.iter_mut().enumerate() {
            let f = row[col].div(pivot[col]);
            for (x, &v) in row[col..].iter_mut().zip(&pivot[col..]) {
                *x = x.sub(f.mul(v));
            }
            b[col + 1 + r] = b[col + 1 + r].sub(f.mul(b[col]));
        }
    }
    let mut x = vec![C(0.0, 0.0); n];
    for row in (0..n).rev() {
        let s = (row + 1..n).fold(b[row], |s, k| s.sub(a[row][k].mul(x[k])));
        x[row] = s.div(a[row][row]);
    }
    x
}

/// The energy reflection coefficient |r|² of a wave of wavenumber `k` (in 1/a0) coming from
/// the fine chain (m = K = a0 = 1) onto coarse points `spacings` apart (then `h` apart for
/// good), the first one d = (1 + s₀)/2 beyond the last atom (the centre of its Voronoi cell,
/// which starts half a spacing beyond that atom). Unknowns: r (u_j = e^{ikj} + r e^{−ikj} on
/// the atoms j ≤ 0, exact there), the explicit points' displacements, and t (p_i = t e^{iq(i−N)}
/// beyond them, q the coarse chain's wavenumber at the same ω; |e^{iq}| < 1 above its band).
fn reflection(k: f64, spacings: &[f64], h: f64) -> f64 {
    let w2 = 4.0 * (k / 2.0).sin().powi(2);
    let s: Vec<f64> = spacings.iter().copied().chain(std::iter::repeat_n(h, 5)).collect();
    let nb = s.len();
    let d = 0.5 + s[0] / 2.0;
    let mass = |i: usize| {
        if i == 0 {
            s[0]
        } else if i < nb {
            (s[i - 1] + s[i]) / 2.0
        } else {
            h
        }
    };
    let spring = |i: usize| 1.0 / if i < nb { s[i] } else { h };
    let c = 1.0 - w2 * h / (2.0 / h);
    let eq = if c.abs() <= 1.0 { C::expi(c.acos()) } else { C(c + c.signum() * -(c * c - 1.0).sqrt(), 0.0) };
    let n = nb + 2;
    let mut a = vec![vec![C(0.0, 0.0); n]; n];
    let mut b = vec![C(0.0, 0.0); n];
    let add = |a: &mut Vec<Vec<C>>, row: usize, i: usize, coef: f64| {
        if i < nb {
            a[row][1 + i] = a[row][1 + i].add(C(coef, 0.0));
        } else {
            let mut z = C(coef, 0.0);
            for _ in nb..i {
                z = z.mul(eq);
            }
            a[row][nb + 1] = a[row][nb + 1].add(z);
        }
    };
    let (kg, e) = (1.0 / d, C::expi(k));
    let diag = 1.0 + kg - w2;
    a[0][0] = C(diag, 0.0).sub(e);
    b[0] = C(-diag, 0.0).add(C(1.0, 0.0).div(e));
    add(&mut a, 0, 0, -kg);
    for i in 0..=nb {
        let row = 1 + i;
        if i == 0 {
            a[row][0] = C(-kg, 0.0);
            b[row] = C(kg, 0.0);
            add(&mut a, row, 0, kg + spring(0) - w2 * mass(0));
            add(&mut a, row, 1, -spring(0));
        } else {
            add(&mut a, row, i, spring(i - 1) + spring(i) - w2 * mass(i));
            add(&mut a, row, i - 1, -spring(i - 1));
            add(&mut a, row, i + 1, -spring(i));
        }
    }
    solve(a, b)[0].norm2()
}

/// `reflection` averaged over the energy spectrum of `peribridge rk`'s packet at k h = `kh`
/// (envelope e^{−x²/2s²}, s = min(6/k, 400 Å): energy ∝ ω² e^{−(q−k)² s²}).
fn packet_reflection(kh: f64, a0: f64, spacings: &[f64], n: f64) -> f64 {
    let k = kh / (n * a0);
    let s = (6.0 / k).min(400.0);
    let half = 4.0 / (s * 2f64.sqrt());
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..=160 {
        let q = k - half + 2.0 * half * i as f64 / 160.0;
        let w = (-((q - k) * s).powi(2)).exp() * (q * a0 / 2.0).sin().powi(2);
        num += w * reflection(q * a0, spacings, n);
        den += w;
    }
    num / den
}

/// The model is exact where the answer is known: a "coarse" chain of spacing a0 is the fine
/// chain itself, and reflects nothing; the shipped junction (one 5 a0 cell after a 3 a0 gap)
/// reflects as (kh)⁴ at low k.
#[test]
fn the_harmonic_junction_model_is_exact_where_the_answer_is_known() {
    for k in [0.05, 0.3, 1.0, 2.0] {
        let r = reflection(k, &[], 1.0);
        assert!(r < 1e-24, "the uniform chain reflects {r:e} at k a0 = {k}");
    }
    let (r1, r2) = (reflection(0.1 / 5.0, &[5.0], 5.0), reflection(0.2 / 5.0, &[5.0], 5.0));
    let order = (r2 / r1).log2();
    eprintln!("shipped junction: R(kh 0.1) = {r1:.3e}, R(0.2) = {r2:.3e}, order {order:.3}");
    assert!((order - 4.0).abs() < 0.05, "R ∝ (kh)^{order}");
}

/// The coupled run's R(kh) with no filter (`peribridge rk configs/wavepacket1d.toml`) at G = 1
/// is the harmonic junction's, at kh = 0.5 and 0.9 within 2 % of the model averaged over the
/// packet's spectrum, for M's uniform grid up to T (measured 0.1–0.2 %) and for the shipped
/// graded junction (`peridynamics.grading`). So the floor was the linear junction — the
/// 5-atom mass next to a single atom across a massless 3 a0 gap — and not the absorber, the
/// time stepping or the anharmonicity. The shipped scene (graded, G = 4/3, which the model
/// does not cover) holds the R(0.9) ≤ 1e-3.
#[test]
fn the_junction_floor_is_the_harmonic_junctions_reflection() {
    let shipped = Scene::load(Path::new("configs/wavepacket1d.toml")).unwrap();
    assert!(!shipped.peridynamics.grading.is_empty());
    let mut graded = shipped.clone();
    graded.peridynamics.stabilization = 1.0;
    let mut uniform = graded.clone();
    uniform.peridynamics.grading.clear();
    let (a0, n) = (shipped.lattice.a0, shipped.regions.cell[0] as f64);
    let run = |base: &Scene| {
        let tmp = tempfile::tempdir().unwrap();
        peribridge::rk::sweep(base, &[0.5, 0.9], &[FilterKind::None], &[], false, &tmp.path().join("rk"), false).unwrap()
    };
    for base in [uniform, graded] {
        let spacings = if base.peridynamics.grading.is_empty() { vec![n] } else { base.peridynamics.grading.clone() };
        for p in run(&base) {
            let model = packet_reflection(p.kh, a0, &spacings, n);
            eprintln!("G = 1, spacings {spacings:?} a0, k h = {}: R = {:.4e} coupled, {model:.4e} harmonic junction", p.kh, p.reflected);
            assert!((p.reflected / model - 1.0).abs() < 0.02, "kh = {}: coupled {} against the model's {model}", p.kh, p.reflected);
        }
    }
    let points = run(&shipped);
    eprintln!(
        "shipped (G = {}): R(0.5) = {:.3e}, R(0.9) = {:.3e}",
        shipped.peridynamics.stabilization, points[0].reflected, points[1].reflected
    );
    assert!(points[1].reflected <= 1e-3, "shipped: R(0.9) = {}", points[1].reflected);
}
