"""M's dispersion against the atoms', without coupling (docs/join2d.md section 14).

The cell means of wave2d's pulse (Eq. 33, radial; a0 = 2.878 Å, Morse φ'' at r0) are evolved
exactly, Bloch mode by Bloch mode, on a periodic 480 × 480 triangular lattice (the atoms) and on
its 160 × 160 super-lattice of 3 × 3 cells (M, lumped mass 9m) with a per-line symbol g(w), and
e_M = ‖u_M − ū_atoms‖ / ‖ū_atoms‖ is taken over M's region of wave2d (outside A ∪ T).
Run: .venv/bin/python scripts/dispersion_study.py   (numpy only; about 1 s)
"""
import numpy as np

A0, D, A, MASS, FTM2V = 2.878, 0.0965, 2.71, 26.98, 9648.533
K = 2 * D * A * A
N, n = 480, 3
NM = N // n
DIRS = [np.array([1.0, 0.0]), np.array([0.5, np.sqrt(3) / 2]), np.array([-0.5, np.sqrt(3) / 2])]
W = lambda x: 2 * (1 - np.cos(x))


def pulse(x, y, c):
    r = np.hypot(x - c[0], y - c[1])
    mag = np.where(r <= 240.0, 0.01 * np.exp(-r * r / (2 * 80.0**2)) * (1 + 0.08 * np.cos(2 * np.pi * r / 40.0)), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(r > 0, mag * (x - c[0]) / r, 0.0), np.where(r > 0, mag * (y - c[1]) / r, 0.0)


def evolve(ux, uy, size, mass, t, g=W):
    """cos(√D t) u for the lattice of `size` × `size` sites (lattice coordinates along e1, e2)."""
    f = np.fft.fftfreq(size) * 2 * np.pi
    t1, t2 = np.meshgrid(f, f, indexing="ij")
    dxx = dxy = dyy = 0
    for e, th in zip(DIRS, [t1, t2, t2 - t1]):
        gl = g(th)
        dxx, dxy, dyy = dxx + K * e[0] ** 2 * gl, dxy + K * e[0] * e[1] * gl, dyy + K * e[1] ** 2 * gl
    dxx, dxy, dyy = (v * FTM2V / mass for v in (dxx, dxy, dyy))
    tr, det = dxx + dyy, dxx * dyy - dxy**2
    disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0))
    l1, l2 = tr / 2 + disc, np.maximum(tr / 2 - disc, 0)
    c1, c2 = np.cos(np.sqrt(l1) * t), np.cos(np.sqrt(l2) * t)
    dl = l1 - l2
    ok = dl > 1e-12 * np.maximum(l1, 1e-30)
    s1 = np.where(ok, (c1 - c2) / np.where(ok, dl, 1), 0.0)
    s0 = np.where(ok, (l1 * c2 - l2 * c1) / np.where(ok, dl, 1), c1)
    fx, fy = np.fft.fft2(ux), np.fft.fft2(uy)
    return np.real(np.fft.ifft2((s1 * dxx + s0) * fx + s1 * dxy * fy)), np.real(np.fft.ifft2(s1 * dxy * fx + (s1 * dyy + s0) * fy))


i, j = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
X, Y = A0 * (i + 0.5 * j), A0 * (np.sqrt(3) / 2 * j)
centre = A0 * np.array([N / 2 + N / 4, np.sqrt(3) / 2 * N / 2])
ux, uy = pulse(X, Y, centre)
cg = lambda v: v.reshape(NM, n, NM, n).mean(axis=(1, 3))
m0 = cg(ux), cg(uy)
CX, CY = cg(X), cg(Y)
region = (np.abs(CX - centre[0]) > 90 * A0) | (np.abs(CY - centre[1]) > 90 * A0 * np.sqrt(3) / 2)
TIMES = [4, 5, 10]
ref = {t: tuple(map(cg, evolve(ux, uy, N, MASS, t))) for t in TIMES}


def e_m(g):
    out = []
    for t in TIMES:
        bx, by = evolve(*m0, NM, n * n * MASS, t, g)
        rx, ry = ref[t]
        out.append(100 * np.sqrt((((bx - rx) ** 2 + (by - ry) ** 2) * region).sum() / (((rx**2 + ry**2) * region).sum())))
    return " / ".join(f"{e:.1f}" for e in out)


def rational(xmax=3.0):
    x = np.linspace(1e-3, xmax, 800)
    w, t = W(x), n * n * W(x / n)
    a = np.stack([w**2 / t, w**3 / t, -w, -(w**2)], 1)
    a2, a3, b1, b2 = np.linalg.lstsq(a, 1 - w / t, rcond=None)[0]
    return lambda th: (W(th) + a2 * W(th) ** 2 + a3 * W(th) ** 3) / (1 + b1 * W(th) + b2 * W(th) ** 2)


wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi
print("e_M at", " / ".join(map(str, TIMES)), "ps, in M's region:")
print("  lumped mesh              ", e_m(W))
print("  rational line correction ", e_m(rational()))
print("  the atoms' T per line    ", e_m(lambda th: n * n * W(wrap(th) / n)))
