//! Scene files: TOML, `deny_unknown_fields`, a `version` key. A scene names the lattice, the
//! material (the LAMMPS `pair_style`/`pair_coeff` lines used verbatim, and optionally their
//! analytic Rust form for Cauchy–Born), the regions, the initial condition, the time steps and
//! the outputs. All quantities are in LAMMPS `metal` units (see [`crate::units`]).

mod commands;
pub mod data_file;
pub mod defects;
mod error;
mod geometry;
mod validate;

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use commands::{LammpsSpec, UserCommand, RESERVED_GROUPS};
pub use defects::DefectsSpec;
pub use error::SceneError;
pub use geometry::{Geometry, Region, Site};

use crate::lattice::{LatticeKind, Ordering};
use crate::material::AnalyticPotential;
use crate::peridynamics::Influence;

/// Largest displacement (in a0) a scene may start with and the blow-up guards accept before
/// they stop a run.
pub const MAX_DISPLACEMENT: f64 = 0.5;

/// The bytes of a regular file of at most `cap` bytes. The kind is checked before the file is
/// opened (opening a FIFO waits for a writer, `/dev/zero` never ends), the file opened without
/// blocking (a FIFO put in its place in between does not wait either), and the kind checked
/// again after.
pub fn read_regular(path: &Path, cap: u64) -> std::io::Result<Vec<u8>> {
    use std::io::{Error, ErrorKind, Read};
    use std::os::unix::fs::OpenOptionsExt;
    let not_regular = || Error::new(ErrorKind::InvalidInput, "not a regular file");
    let too_large = || Error::new(ErrorKind::InvalidInput, format!("larger than {cap} bytes"));
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(not_regular());
    }
    if meta.len() > cap {
        return Err(too_large());
    }
    let file = std::fs::OpenOptions::new().read(true).custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32).open(path)?;
    if !file.metadata()?.is_file() {
        return Err(not_regular());
    }
    let mut bytes = Vec::new();
    file.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(too_large());
    }
    Ok(bytes)
}

/// The largest potential or table file read: 256 MiB. LAMMPS's own potentials are at most a
/// few MB; a pair table of 10⁶ points, far finer than any needs, is ~60 MB.
pub const MAX_POTENTIAL_BYTES: u64 = 256 << 20;

/// The bytes of a file a scene names and LAMMPS will open (a structure, a potential, a table),
/// read before LAMMPS or anything else reads it: a regular file of at most `cap` bytes
/// ([`read_regular`]) that is text (no NUL byte in its first 4 KiB: a file of zero bytes is no
/// LAMMPS input) and, with `header`, has it as the second word of a line of those 4 KiB after
/// the first (a data file's `N atoms`; LAMMPS skips the first line).
pub fn read_scene_file(path: &Path, cap: u64, header: Option<&str>) -> Result<Vec<u8>, String> {
    let bytes = read_regular(path, cap).map_err(|e| e.to_string())?;
    let head = &bytes[..bytes.len().min(4096)];
    if head.contains(&0) {
        return Err("is not text (it holds NUL bytes)".into());
    }
    if let Some(word) = header {
        if !String::from_utf8_lossy(head).lines().skip(1).any(|l| l.split_whitespace().nth(1) == Some(word)) {
            return Err(format!("has no LAMMPS data file header (no \"N {word}\" line)"));
        }
    }
    Ok(bytes)
}

/// The largest scene file read (bytes).
pub const MAX_SCENE_BYTES: u64 = 1 << 20;

/// The scene format version this build reads.
pub const SCENE_VERSION: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Must be [`SCENE_VERSION`].
    pub version: u32,
    /// Names the run directory (`runs/<name>-<mode>`).
    pub name: String,
    pub lattice: LatticeSpec,
    pub material: MaterialSpec,
    pub regions: RegionsSpec,
    pub initial: InitialCondition,
    pub time: TimeSpec,
    /// What T's filter cells do (the absorber when absent).
    #[serde(default)]
    pub filter: FilterSpec,
    /// The PD body of the macro region (all defaults when absent).
    #[serde(default)]
    pub peridynamics: PeridynamicsSpec,
    /// The T ↔ M join of a coupled run (the interface bond when absent).
    #[serde(default)]
    pub coupling: CouplingSpec,
    #[serde(default)]
    pub output: OutputSpec,
    /// The user's own LAMMPS commands (none when absent).
    #[serde(default, skip_serializing_if = "LammpsSpec::is_empty")]
    pub lammps: LammpsSpec,
    /// Vacancies, voids and slits in A (a perfect crystal when absent).
    #[serde(default, skip_serializing_if = "DefectsSpec::is_empty")]
    pub defects: DefectsSpec,
    /// A displacement prescribed on the domain's outer boundary (none when absent: free).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load: Option<LoadSpec>,
}

/// A displacement prescribed on the domain's outer boundary ([`crate::scene::Geometry::outer_cells`]:
/// M's outermost ring of points in a coupled run, the atoms of those cells in the baseline):
/// u_i(X, t) = s(t) Σ_j H_ij (X_j − C_j), C the domain's centre, ramped by
/// s(t) = t/τ − sin(2πt/τ)/2π for t < τ and 1 after: velocity and acceleration zero at both
/// ends of the ramp, so that it starts and stops without a jerk's waves.
/// The atoms feel it only through M and T.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// H, the displacement gradient at full load: one row per component, one column per axis
    /// (the lattice's dimension each).
    pub gradient: Vec<Vec<f64>>,
    /// τ, the ramp's length (ps).
    pub ramp: f64,
    /// γ (ps⁻¹): a viscous damping of every atom and M point, v̇ = … − γ v, that takes the run
    /// to the static solution under the load (none when absent: dynamics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
}

impl LoadSpec {
    /// H as an M3 (zero beyond the lattice's dimension).
    pub fn h(&self) -> crate::tensor::M3 {
        std::array::from_fn(|i| std::array::from_fn(|j| self.gradient.get(i).and_then(|r| r.get(j)).copied().unwrap_or(0.0)))
    }

    /// s(t) and ds/dt at time t (ps).
    pub fn factor(&self, t: f64) -> (f64, f64) {
        if t >= self.ramp {
            return (1.0, 0.0);
        }
        let w = 2.0 * std::f64::consts::PI / self.ramp;
        (t / self.ramp - (w * t).sin() / (2.0 * std::f64::consts::PI), (1.0 - (w * t).cos()) / self.ramp)
    }

    /// The displacement and velocity at time t of the boundary point at X − C = `x`.
    pub fn at(&self, t: f64, x: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let (s, s_dot) = self.factor(t);
        let hx = crate::tensor::mat_vec(&self.h(), x);
        (hx.map(|c| s * c), hx.map(|c| s_dot * c))
    }
}

/// How T and M are joined (docs/design.md section 2; docs/coupling.md compares the three).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InterfaceKind {
    /// One bond from T's last atom to M's first point with the Cauchy–Born energy of the gap:
    /// no ghost force and energy-conserving, for nearest-neighbour pair potentials (1-D only).
    Bond,
    /// The 2-D seam of Cauchy–Born triangles between T's outer atoms and M's first rings
    /// (`docs/join2d.md`): no ghost force under any uniform strain, corners included, and
    /// energy-conserving, for nearest-neighbour pair potentials (2-D only; the 2-D default).
    Seam,
    /// The paper's traction-force match (Sec. 2.4, option 1): T's last cell centre is a ghost
    /// PD point, and its PD force acts on the cell's centre of mass r_α (Eq. 14).
    /// Energy-conserving, but a loaded cell face contracts: it has ghost forces.
    Traction,
    /// The paper's displacement match (Sec. 2.4, option 2; docs/design.md section 2): T's last cell centre is a ghost PD point that M sees, and `pad_atoms` virtual atoms
    /// beyond T follow the PD field, so that T's atoms keep a bulk environment. No ghost force
    /// for any potential (EAM included) but not conservative.
    Displacement,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSpec {
    /// The join (default: `bond` for the chain, `seam` in 2-D; see [`Scene::interface`]).
    #[serde(default)]
    pub interface: Option<InterfaceKind>,
    /// Virtual atoms beyond T (displacement interface only; default: one PD cell's atoms).
    /// They must cover the potential's reach of T's last atom: 1 for nearest-neighbour pairs,
    /// two cutoffs for EAM (the density of a neighbour's neighbours).
    pub pad_atoms: Option<usize>,
    /// How 2-D M puts the atoms' dispersion back (default `lines`; 1-D takes `none` only).
    /// The older key `mass_matrix` is read too, with `lumped` for `none` and `corrected` for
    /// `mass`.
    #[serde(default, alias = "mass_matrix")]
    pub dispersion: Option<Dispersion>,
}

/// How 2-D M's mesh, the super-lattice n times coarser than the atoms' and so with n² times
/// their dispersion, puts the atoms' own back (`docs/join2d.md` sections 12 and 14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dispersion {
    /// Lumped masses ρ Σ A_e / 3 and the mesh's stiffness alone.
    #[serde(alias = "lumped")]
    None,
    /// The lumped inverse mass with the consistent mass's correction at weight α: the
    /// lattice's (qh)² term of the longitudinal wave along the rows.
    #[serde(alias = "corrected")]
    Mass,
    /// Lumped masses and a stiffness per lattice line in the differences of orders 2–5
    /// (`coupling::dispersion`): the atoms' dispersion in every direction and polarisation.
    Lines,
}

impl InterfaceKind {
    /// The name a scene file uses.
    pub fn name(self) -> &'static str {
        match self {
            InterfaceKind::Bond => "bond",
            InterfaceKind::Traction => "traction",
            InterfaceKind::Displacement => "displacement",
            InterfaceKind::Seam => "seam",
        }
    }
}

/// The filter cells of T (`regions.filter_cells` of them, next to M).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterKind {
    /// Nothing: every cell of T is a free MMMD cell.
    None,
    /// The paper's filter (Sec. 2.3, Eq. 26): S_i frozen at S_i⁰. Conservative: it releases no
    /// energy (docs/design.md section 2), kept to show that.
    Frozen,
    /// The stadium absorber (`src/mmmd/absorber.rs`): damping of the velocity left after
    /// projecting onto a smooth field, ramped over the filter cells.
    Absorber,
}

/// The scene's own word (`kind = "absorber"`), for messages and plots.
impl std::fmt::Display for FilterKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FilterKind::None => "none",
            FilterKind::Frozen => "frozen",
            FilterKind::Absorber => "absorber",
        })
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterSpec {
    #[serde(default = "default_filter_kind")]
    pub kind: FilterKind,
    /// The absorber's damping rate at the T | M interface (ps⁻¹).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// The absorber's knot spacing, in PD spacings h.
    #[serde(default = "default_knot_spacing")]
    pub knot_spacing: f64,
}

fn default_filter_kind() -> FilterKind {
    FilterKind::Absorber
}
fn default_gamma() -> f64 {
    10.0
}
fn default_knot_spacing() -> f64 {
    1.75
}

impl Default for FilterSpec {
    fn default() -> Self {
        FilterSpec { kind: default_filter_kind(), gamma: default_gamma(), knot_spacing: default_knot_spacing() }
    }
}

/// The macro region's PD discretisation (docs/design.md section 2, "M in 1-D").
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeridynamicsSpec {
    /// Horizon δ in PD spacings h (= regions.cell × a0). Default 1: with G = 1 the chain is
    /// then the local Cauchy–Born chain and carries kh = 0.9 (docs/peridynamics.md).
    #[serde(default = "default_horizon")]
    pub horizon: f64,
    /// Influence function ω: constant (default), inverse or gaussian.
    #[serde(default = "default_influence")]
    pub influence: Influence,
    /// Stabilisation coefficient G of the non-affine bond term (Silling 2017); 0 turns it off.
    #[serde(default = "default_stabilization")]
    pub stabilization: f64,
    /// The spacings (in a0) of a coupled chain's first PD points, from T's last atom on, before
    /// the grid of h: a graded junction (docs/coupling.md, "The junction floor"). Empty: none.
    /// They replace M's first cells, whose points they must end on the grid of.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grading: Vec<f64>,
}

fn default_horizon() -> f64 {
    1.0
}
fn default_influence() -> Influence {
    Influence::Constant
}
fn default_stabilization() -> f64 {
    1.0
}

impl Default for PeridynamicsSpec {
    fn default() -> Self {
        PeridynamicsSpec {
            horizon: default_horizon(),
            influence: default_influence(),
            stabilization: default_stabilization(),
            grading: Vec::new(),
        }
    }
}

/// The lattice. A scene gives its spacing as `a0`, the nearest-neighbour distance, or as
/// `constant`, LAMMPS's own `lattice` scale (the cube edge of sc, bcc, fcc and diamond: `lattice
/// fcc 4.05` is a0 = 4.05/√2 = 2.864 Å, `lattice bcc 2.8553` a0 = 2.8553 × √3/2 = 2.473 Å);
/// it is kept, and stored, as `a0`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, try_from = "LatticeInput")]
pub struct LatticeSpec {
    pub kind: LatticeKind,
    /// Nearest-neighbour distance (Å).
    pub a0: f64,
    /// Start from the relaxed free-ended lattice (a LAMMPS `minimize` of the whole domain)
    /// instead of the perfect one, for potentials whose free surfaces are not in equilibrium
    /// (EAM, longer-range pairs). Displacements are measured from the relaxed positions.
    #[serde(default)]
    pub relax: bool,
    /// Several species on the sites (`"l12"` on fcc, `"b2"` on bcc): which atom type each site
    /// holds. The types' elements and masses are `material.elements` and `material.masses`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ordering: Option<Ordering>,
    /// The user's own reference structure: a LAMMPS data file (`atom_style atomic`) with one
    /// atom on each of the scene's sites, within 0.25 a0 (relaxed surfaces, a structure relaxed
    /// by the user's own LAMMPS), of the site's type. Its positions are the reference that
    /// displacements are measured from, as `relax` makes them (`md::structure`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub read_data: Option<String>,
    /// The digest of `read_data`'s bytes when the scene was read ([`file_digest`]), kept in
    /// the stored scene of a run: a resumed run and `compare` check that the structure is
    /// the one the run started from. Written by peribridge; a scene file need not give it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub read_data_digest: Option<String>,
    /// `constant` as the scene wrote it, if it gave the spacing so: messages speak of the key
    /// and the value the user wrote (a stored scene keeps `a0`).
    #[serde(skip_serializing)]
    pub constant: Option<f64>,
}

impl LatticeSpec {
    /// The spacing as the scene wrote it, with its other form: `lattice.constant = 4.4 Å
    /// (a0 = 3.111 Å, …)` or `lattice.a0 = 2.86 Å (LAMMPS's `lattice fcc` constant 4.05 Å)`.
    pub fn spacing_as_written(&self) -> String {
        let c = self.kind.lammps_constant(self.a0);
        if let Some(given) = self.constant {
            format!("lattice.constant = {given} Å (a0 = {:.6} Å, the nearest-neighbour distance)", self.a0)
        } else if (c - self.a0).abs() > 1e-12 * self.a0 {
            format!("lattice.a0 = {} Å (LAMMPS's `lattice {}` constant {c:.6} Å)", self.a0, self.kind)
        } else {
            format!("lattice.a0 = {} Å", self.a0)
        }
    }

    /// The scene key of the spacing as written: `lattice.constant` or `lattice.a0`.
    pub fn spacing_key(&self) -> &'static str {
        if self.constant.is_some() {
            "lattice.constant"
        } else {
            "lattice.a0"
        }
    }
}

/// FNV-1a (64 bits) of a structure file's bytes, in hex: a fingerprint that stays the same from
/// one build to the next (std's hasher may not); `None` if [`data_file::scan`] refuses the file.
pub fn file_digest(path: &str) -> Option<String> {
    data_file::scan(path).ok().map(|s| s.digest)
}

/// FNV-1a (64 bits) of `bytes`, in hex ([`file_digest`]).
pub fn digest(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3));
    format!("{h:016x}")
}

/// `[lattice]` as written: `a0` or `constant`, exactly one.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LatticeInput {
    kind: LatticeKind,
    a0: Option<f64>,
    constant: Option<f64>,
    #[serde(default)]
    relax: bool,
    #[serde(default)]
    ordering: Option<Ordering>,
    #[serde(default)]
    read_data: Option<String>,
    #[serde(default)]
    read_data_digest: Option<String>,
}

impl TryFrom<LatticeInput> for LatticeSpec {
    type Error = String;
    fn try_from(l: LatticeInput) -> Result<Self, String> {
        let constant = match l.kind {
            k if k.is_cubic() => format!("the cube edge, LAMMPS's scale in `lattice {k}`"),
            LatticeKind::Triangular => "the spacing, as in LAMMPS's `lattice hex`".into(),
            _ => "the spacing".into(),
        };
        let a0 = match (l.a0, l.constant) {
            (Some(a0), None) => a0,
            (None, Some(c)) if !(c.is_finite() && c > 0.0) => {
                return Err(format!("`lattice.constant`: {c} is not accepted: a finite number > 0 (Å)"))
            }
            (None, Some(c)) => c / l.kind.constant_per_a0(),
            (Some(_), Some(_)) => {
                return Err(format!("`lattice`: give a0 (the nearest-neighbour distance) or constant ({constant}), not both"))
            }
            (None, None) => return Err(format!("`lattice`: give a0 (the nearest-neighbour distance, Å) or constant ({constant}, Å)")),
        };
        let read_data_digest = l.read_data_digest.or_else(|| l.read_data.as_deref().and_then(file_digest));
        Ok(LatticeSpec {
            kind: l.kind,
            a0,
            relax: l.relax,
            ordering: l.ordering,
            read_data: l.read_data,
            read_data_digest,
            constant: l.constant,
        })
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Atomic mass (g/mol) of a scene of one atom type; `masses` instead gives one per type.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// The element of each LAMMPS atom type (chemical symbols, type 1 first): the dumps'
    /// element column, and checked against the element list of a `pair_coeff * * FILE E1 …`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elements: Option<Vec<String>>,
    /// The mass of each atom type (g/mol), with `elements`; set after `pair_coeff`, so they
    /// win over the masses an `eam/alloy` file sets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub masses: Option<Vec<f64>>,
    /// The LAMMPS `pair_style` arguments, verbatim (e.g. `"morse 4.317"`).
    pub pair_style: String,
    /// The LAMMPS `pair_coeff` arguments, one entry per command, verbatim.
    pub pair_coeff: Vec<String>,
    /// The same potential in analytic form, for the Cauchy–Born material; checked against
    /// LAMMPS's energy of deformed periodic cells before every run.
    #[serde(default)]
    pub analytic: Option<AnalyticPotential>,
    /// Where the PD's Cauchy–Born material comes from: `analytic` (the default when
    /// `analytic` is given) or `lammps` (a table fitted to LAMMPS itself: any potential).
    #[serde(default)]
    pub cauchy_born: Option<CauchyBornSource>,
    /// Largest Green–Lagrange strain component the LAMMPS table covers (default 0.01).
    #[serde(default)]
    pub table_range: Option<f64>,
    /// Relax the motif's atoms inside every deformed cell of the LAMMPS table (LAMMPS
    /// `minimize` at fixed box): the relaxed-ion response. Default: on for non-Bravais
    /// lattices (diamond), where it is the physics; off turns it into the unrelaxed response.
    #[serde(default)]
    pub relax_basis: Option<bool>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CauchyBornSource {
    Analytic,
    Lammps,
}

/// Where the regions lie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// 1-D: A from the free left end (x = 0), then T, then M to the right (the paper's Fig. 6).
    OneSided,
    /// A at the centre, T around it, M around both, each a parallelogram of the lattice's own
    /// axes (for the triangular lattice, A has 60° and 120° corners).
    Centered,
    /// The paper's Fig. 11 for the triangular lattice: the domain, A and A ∪ T are rectangles of
    /// atom rows (`atomistic`, `macro_points × cell` atoms per row and rows), centred; the
    /// cells are the super-lattice's, and where they cross A ∪ T's rectangle the jag belongs
    /// to T ([`Geometry`]).
    Rectangle,
    /// A strip of the triangular lattice periodic along the interface (for R(k, θ)):
    /// A from the free end of the strip's normal axis, then T, then M to a free far end, with
    /// the interface at `regions.interface_angle` to a lattice row. `atomistic` is
    /// [A's atoms along the normal, the strip's atoms across it], `macro_points` [M's points
    /// along the normal, cells across] ([`Geometry`], docs/coupling.md "R(k, θ)").
    Strip,
}

/// The periodic axis of a strip: LAMMPS's periodic box [lo, lo + length) along `axis`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Period {
    pub axis: usize,
    pub lo: f64,
    pub length: f64,
}

impl Period {
    /// Periodic lengths of x and y, 0 on the free one (the seam's and the mesh's convention).
    pub fn lengths(&self) -> [f64; 2] {
        let mut l = [0.0; 2];
        l[self.axis] = self.length;
        l
    }

    /// `x` moved by whole periods into [lo, lo + length).
    pub fn wrap(&self, mut x: [f64; 3]) -> [f64; 3] {
        x[self.axis] = self.lo + (x[self.axis] - self.lo).rem_euclid(self.length);
        x
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionsSpec {
    /// `one_sided` (default for the chain) or `centered` (default otherwise).
    #[serde(default)]
    pub layout: Option<Layout>,
    /// Atoms of the atomistic region A along each lattice axis.
    pub atomistic: Vec<usize>,
    /// Atoms of one supercell (and one PD cell) along each lattice axis: the PD spacing is
    /// `cell × a0` on the super-lattice.
    pub cell: Vec<usize>,
    /// Thickness of the transition zone T, in cells.
    pub transition_cells: usize,
    /// How many of T's cells, next to M, filter or absorb.
    pub filter_cells: usize,
    /// The PD grid. `one_sided`: points to the right of T (the paper's 150). `centered`: the
    /// whole grid along each axis, of which A ∪ T is cut out (the paper's 160 × 160).
    pub macro_points: Vec<usize>,
    /// `strip` only: the angle (degrees) of the interface to a lattice row, a multiple of 30.
    /// 0, 60, 120: the interface along a row (close-packed; the normal is y, periodic along
    /// x); 30, 90, 150: across the rows (the normal is x along a row, periodic along y).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interface_angle: Option<f64>,
}

/// The initial displacement (and velocity) of every atom and PD point.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialCondition {
    /// Eqs. (32)/(33): u = A e^{−r²/2σ²}(1 + b cos 2πr/H) for r ≤ L_c, else 0, zero velocity;
    /// r is the distance from the pulse centre (1-D: x; 2-D: radial, along r̂).
    GaussianPulse {
        amplitude: f64,
        sigma: f64,
        modulation: f64,
        wavelength: f64,
        cutoff: f64,
        /// Pulse centre (Å); default: x = 0 for `one_sided`, the centre of A for `centered`.
        #[serde(default)]
        center: Option<Vec<f64>>,
    },
    /// A narrow-band packet u = A e^{−(x−x₀)²/2s²} cos(k(x−x₀)) moving in +x with the chain's
    /// dispersion relation (section 4, wavepacket1d); in a strip, x is the strip's normal
    /// coordinate and the packet plane and longitudinal, with the lattice's dispersion along it.
    Wavepacket { amplitude: f64, width: f64, center: f64, wavenumber: f64 },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Δt_a, LAMMPS's `timestep` (ps).
    pub md_step: f64,
    /// Δt_m of the PD body (ps); also the unit of `output.profiles`.
    pub macro_step: f64,
    /// Time steps of the transition cells' variables (ps).
    #[serde(default)]
    pub transition: Option<TransitionSteps>,
    /// Length of the run (ps).
    pub duration: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionSteps {
    /// Δt_r of the cell centres r_α.
    pub r: f64,
    /// Δt_φ of the cell deformations φ_α.
    pub phi: f64,
    /// Δt_s of the internal coordinates S_i.
    pub s: f64,
    /// How φ and S advance: `impulse` (the default: symplectic velocity Verlet with impulse
    /// multiple time stepping) or `gear` (the paper's Gear predictor–corrector, Sec. 2.4).
    #[serde(default)]
    pub integrator: TransitionIntegrator,
}

/// The integrator of the cells' φ and S (r always takes velocity Verlet).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TransitionIntegrator {
    #[default]
    Impulse,
    Gear,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Profile (1-D) or field (2-D, 3-D) snapshots, in macro steps Δt_m.
    #[serde(default)]
    pub profiles: Vec<u64>,
    /// Profile (field) snapshot times in ps, each a whole number of macro steps: added to
    /// `profiles` when the scene is read.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub profile_times: Vec<f64>,
    /// Interval of the energy samples (ps); default 100 MD steps.
    #[serde(default)]
    pub energy_interval: Option<f64>,
    /// Also write a LAMMPS dump (for OVITO) every this many MD steps.
    #[serde(default)]
    pub dump_every: Option<u64>,
    /// Times (ps) at which the residual energy in A is reported besides the end.
    #[serde(default)]
    pub residual_times: Vec<f64>,
    /// Checkpoint a coupled run this often (ps) so that `peribridge run --resume` can continue
    /// it after a kill; SIGINT and SIGTERM always checkpoint before stopping.
    #[serde(default)]
    pub checkpoint_interval: Option<f64>,
}

/// Why `peribridge run` takes one species.
pub const ONE_SPECIES_RUN: &str = "the PD body and the transition zone's supercells carry one mass and one material";

impl Scene {
    /// Reads and validates a scene file.
    /// A scene file must be a regular file of at most [`MAX_SCENE_BYTES`] (`/dev/zero` or a FIFO
    /// would otherwise be read without end).
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let cannot = |why: String| SceneError::new("(file)", format!("cannot read {}: {why}", path.display()));
        let bytes = read_regular(path, MAX_SCENE_BYTES).map_err(|e| cannot(e.to_string()))?;
        let text = String::from_utf8(bytes).map_err(|e| cannot(format!("not UTF-8 text ({e})")))?;
        Self::parse(&text)
    }

    /// Parses and validates scene text.
    pub fn parse(text: &str) -> Result<Scene, SceneError> {
        let mut scene: Scene = toml::from_str(text).map_err(SceneError::from_toml)?;
        scene.take_profile_times()?;
        scene.validate()?;
        Ok(scene)
    }

    /// A scene stored elsewhere (a checkpoint's copy), validated as a scene file is.
    pub fn from_value(value: serde_json::Value) -> Result<Scene, SceneError> {
        let scene: Scene = serde_json::from_value(value).map_err(|e| SceneError::new("(stored scene)", e.to_string()))?;
        scene.validate()?;
        Ok(scene)
    }

    pub fn layout(&self) -> Layout {
        self.regions.layout.unwrap_or(match self.lattice.kind {
            LatticeKind::Chain => Layout::OneSided,
            _ => Layout::Centered,
        })
    }

    /// How 2-D M puts the atoms' dispersion back: `coupling.dispersion`, or the default of the
    /// lattice's dimension (none for the chain, the lines otherwise).
    pub fn dispersion(&self) -> Dispersion {
        self.coupling.dispersion.unwrap_or(if self.lattice.kind == LatticeKind::Chain { Dispersion::None } else { Dispersion::Lines })
    }

    /// The T ↔ M join: `coupling.interface`, or the default of the lattice's dimension (the
    /// bond for the chain, the seam otherwise).
    pub fn interface(&self) -> InterfaceKind {
        self.coupling.interface.unwrap_or(if self.lattice.kind == LatticeKind::Chain { InterfaceKind::Bond } else { InterfaceKind::Seam })
    }

    /// MD steps per macro step Δt_m (validated to be an integer).
    pub fn md_steps_per_macro(&self) -> u64 {
        (self.time.macro_step / self.time.md_step).round() as u64
    }

    /// Total MD steps of the run.
    pub fn md_steps(&self) -> u64 {
        (self.time.duration / self.time.md_step).round() as u64
    }

    /// The MD steps at which a run stops to sample: every energy sample, every profile and the
    /// end, in order.
    pub fn stops(&self) -> Vec<u64> {
        let (total, every, per_macro) = (self.md_steps(), self.energy_every(), self.md_steps_per_macro());
        let mut stops: Vec<u64> = (1..=total / every).map(|k| k * every).collect();
        stops.extend(self.output.profiles.iter().map(|p| p * per_macro));
        if let Some(k) = self.output.dump_every {
            // A coupled run writes its dumps itself, at its stops (a checkpoint's step must be one).
            stops.extend((1..=total / k).map(|j| j * k));
        }
        stops.push(total);
        stops.retain(|&s| s > 0);
        stops.sort_unstable();
        stops.dedup();
        stops
    }

    /// MD steps between energy samples.
    pub fn energy_every(&self) -> u64 {
        self.output.energy_interval.map_or(100, |t| (t / self.time.md_step).round() as u64)
    }

    /// The source of the PD's Cauchy–Born material.
    pub fn cauchy_born_source(&self) -> CauchyBornSource {
        self.material.cauchy_born.unwrap_or(if self.material.analytic.is_some() {
            CauchyBornSource::Analytic
        } else {
            CauchyBornSource::Lammps
        })
    }

    /// Whether the LAMMPS table relaxes the motif inside each deformed cell.
    pub fn relax_basis(&self) -> bool {
        self.material.relax_basis.unwrap_or(!self.lattice.kind.is_bravais())
    }

    /// LAMMPS atom types of the scene: one per entry of `material.masses`, else 1.
    pub fn type_count(&self) -> usize {
        self.material.masses.as_ref().map_or(1, Vec::len)
    }

    /// The potential lines of every LAMMPS instance of the scene, after `create_box`; a
    /// potential file found among the linked LAMMPS's potentials is named by its full path.
    pub fn lammps_potential(&self) -> Vec<String> {
        self.potential_lines(&self.resolved_pair_coeff())
    }

    /// The same with the `pair_coeff` lines exactly as the scene gives them (for an input that
    /// must run on another machine: LAMMPS finds the files there in its working directory or
    /// `$LAMMPS_POTENTIALS`).
    pub fn lammps_potential_verbatim(&self) -> Vec<String> {
        self.potential_lines(&self.material.pair_coeff)
    }

    /// `mass * M` first for one species (an `eam/alloy` file's own mass then wins, see
    /// docs/lammps.md); `material.masses` after `pair_coeff`, so that they win.
    fn potential_lines(&self, pair_coeff: &[String]) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(m) = self.material.mass {
            v.push(format!("mass * {m}"));
        }
        v.push(format!("pair_style {}", self.material.pair_style));
        v.extend(pair_coeff.iter().map(|c| format!("pair_coeff {c}")));
        for (t, m) in self.material.masses.iter().flatten().enumerate() {
            v.push(format!("mass {} {m}", t + 1));
        }
        v
    }

    /// PD spacing h of the scene: the super-lattice constant, cell × a0 (the largest over the
    /// axes).
    pub fn pd_spacing(&self) -> f64 {
        self.regions.cell.iter().copied().max().unwrap_or(1) as f64 * self.lattice.a0
    }

    /// What the material layer needs of the scene ([`crate::material::Crystal`]).
    pub fn crystal(&self) -> crate::material::Crystal {
        crate::material::Crystal {
            kind: self.lattice.kind,
            a0: self.lattice.a0,
            ordering: self.lattice.ordering,
            types: self.type_count(),
            pair_style: self.material.pair_style.clone(),
            potential: self.lammps_potential(),
            relax_basis: self.relax_basis(),
            table_range: self.material.table_range.unwrap_or(0.01),
            analytic: self.material.analytic,
        }
    }

    /// The mass of each atom type (g/mol), type 1 first.
    pub fn type_masses(&self) -> Vec<f64> {
        match (&self.material.masses, self.material.mass) {
            (Some(m), _) => m.clone(),
            (None, Some(m)) => vec![m],
            (None, None) => unreachable!("validated: material.mass or material.masses"),
        }
    }

    /// The mean atomic mass per site (g/mol): `material.mass` for one species, the
    /// ordering's fractions of `material.masses` for several (the continuum's density).
    pub fn mass(&self) -> f64 {
        let masses = self.type_masses();
        match self.lattice.ordering {
            Some(o) if masses.len() > 1 => o.fractions().iter().zip(&masses).map(|(f, m)| f * m).sum(),
            _ => masses[0],
        }
    }

    /// The atom type (1-based) of every site of `geometry`: 1, or the ordering's.
    pub fn site_types(&self, geometry: &Geometry) -> Vec<i32> {
        geometry.sites.iter().map(|s| self.lattice.ordering.map_or(1, |o| o.site_type(s.n))).collect()
    }

    /// Refuses several species for `command`, which does not support them (`why`): `baseline`
    /// and `material` take them.
    pub fn check_one_species(&self, command: &str, why: &str) -> Result<(), SceneError> {
        if self.type_count() == 1 {
            return Ok(());
        }
        Err(SceneError::new(
            "material.masses",
            format!(
                "{} atom types are not accepted by `peribridge {command}`: {why}; `peribridge baseline` runs this scene as pure MD and `peribridge material` gives its Cauchy–Born table",
                self.type_count()
            ),
        ))
    }

    /// A scene with no atoms: the PD body fills the domain (one end of the speed–accuracy chart).
    pub fn is_pure_pd(&self) -> bool {
        self.regions.atomistic.iter().all(|&n| n == 0)
    }

    pub fn geometry(&self) -> Geometry {
        Geometry::new(self)
    }

    /// A strip's normal axis (the packet's direction): 1 (y) for an interface along a row
    /// (`interface_angle` ≡ 0 mod 60°), 0 (x) across the rows (≡ 30 mod 60°); 0 otherwise.
    pub fn normal_axis(&self) -> usize {
        match (self.layout(), self.regions.interface_angle) {
            (Layout::Strip, Some(a)) if (a / 30.0).round() as i64 % 2 == 0 => 1,
            _ => 0,
        }
    }

    /// A strip's periodic axis and LAMMPS's box along it: `atomistic[1]` atoms per row along x
    /// (box edges a0/4 from the atoms), or `atomistic[1]` rows along y (edges half a row from
    /// them), so that no displacement below a0/4 moves an atom across; `None` otherwise.
    pub fn period(&self) -> Option<Period> {
        if self.layout() != Layout::Strip {
            return None;
        }
        let (a0, n) = (self.lattice.a0, self.regions.atomistic.get(1).copied().unwrap_or(0) as f64);
        let row = 0.5 * 3f64.sqrt() * a0;
        Some(match self.normal_axis() {
            1 => Period { axis: 0, lo: -0.25 * a0, length: n * a0 },
            _ => Period { axis: 1, lo: -0.5 * row, length: n * row },
        })
    }
}
