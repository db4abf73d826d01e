//! The one unit system: LAMMPS `metal` — Å, ps, eV, g/mol (amu), eV/Å. Checked at start-up
//! (every LAMMPS instance we open runs `units metal`); nothing else is converted anywhere.

/// Acceleration of 1 eV/Å on 1 g/mol, in Å/ps²: LAMMPS's `force->ftm2v` for `metal`
/// (1 / mvv2e with mvv2e = 1.0364269e-4 eV per g/mol·Å²/ps²).
pub const FTM2V: f64 = 1.0 / 1.0364269e-4;

/// LAMMPS `metal` pressure (bar) per eV/Å³: LAMMPS's own `nktv2p` (update.cpp), not the CODATA
/// value.
pub const NKTV2P: f64 = 1.602_176_5e6;

/// Kinetic energy in eV of mass `m` (g/mol) moving at `v2` (Å²/ps²): ½ m v² · mvv2e.
pub fn kinetic_energy(m: f64, v2: f64) -> f64 {
    0.5 * m * v2 / FTM2V
}
