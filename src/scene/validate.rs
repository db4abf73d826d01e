//! Validation of a parsed scene: every failure names the field, the value and what is accepted.

use super::{InitialCondition, Layout, Scene, SCENE_VERSION};
use crate::lattice::LatticeKind;

/// A scene that cannot be run, with the field at fault.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.field.as_str() {
            // toml's own text already names the key and shows the line.
            TOML_FIELD => write!(f, "scene: {}", self.message),
            field => write!(f, "scene: `{field}`: {}", self.message),
        }
    }
}

impl std::error::Error for SceneError {}

const TOML_FIELD: &str = "(toml)";

impl SceneError {
    pub fn new(field: &str, message: impl Into<String>) -> Self {
        SceneError { field: field.to_string(), message: message.into() }
    }

    pub(super) fn from_toml(e: toml::de::Error) -> Self {
        // toml's own text names the key, the line and the accepted keys or type.
        SceneError { field: TOML_FIELD.into(), message: e.to_string().trim_end().to_string() }
    }
}

type Check = Result<(), SceneError>;

fn positive(field: &str, v: f64) -> Check {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SceneError::new(field, format!("{v} is not accepted: a finite number > 0")))
    }
}

/// `x` must be k·`unit` for a whole k ≥ 1.
fn multiple(field: &str, x: f64, unit_field: &str, unit: f64) -> Check {
    positive(field, x)?;
    let k = x / unit;
    if k.round() >= 1.0 && (k - k.round()).abs() < 1e-6 {
        Ok(())
    } else {
        Err(SceneError::new(field, format!("{x} is not an integer multiple of `{unit_field}` = {unit}")))
    }
}

fn per_axis(field: &str, v: &[usize], dim: usize, kind: LatticeKind) -> Check {
    if v.len() != dim {
        return Err(SceneError::new(field, format!("has {} entries; a {kind:?} lattice needs {dim} (one per lattice axis)", v.len())));
    }
    if let Some(z) = v.iter().find(|&&n| n == 0) {
        return Err(SceneError::new(field, format!("{z} is not accepted: every entry must be ≥ 1")));
    }
    Ok(())
}

impl Scene {
    pub(super) fn validate(&self) -> Check {
        if self.version != SCENE_VERSION {
            return Err(SceneError::new(
                "version",
                format!("{} is not supported: this peribridge reads version {SCENE_VERSION}", self.version),
            ));
        }
        if self.name.is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
            return Err(SceneError::new(
                "name",
                format!("{:?} is not accepted: letters, digits, '-', '_' and '.' only (it names the run directory)", self.name),
            ));
        }
        positive("lattice.a0", self.lattice.a0)?;
        self.validate_material()?;
        self.validate_regions()?;
        self.validate_initial()?;
        self.validate_peridynamics()?;
        positive("filter.gamma", self.filter.gamma)?;
        positive("filter.knot_spacing", self.filter.knot_spacing)?;
        self.validate_time()
    }

    fn validate_peridynamics(&self) -> Check {
        let p = &self.peridynamics;
        if !(p.horizon.is_finite() && p.horizon >= 1.0) {
            return Err(SceneError::new(
                "peridynamics.horizon",
                format!("{} is not accepted: a horizon of at least 1 PD spacing (a number ≥ 1, in units of h = cell × a0)", p.horizon),
            ));
        }
        if !(p.stabilization.is_finite() && p.stabilization >= 0.0) {
            return Err(SceneError::new(
                "peridynamics.stabilization",
                format!("{} is not accepted: a finite number ≥ 0 (0 turns the stabilisation off)", p.stabilization),
            ));
        }
        Ok(())
    }

    fn validate_material(&self) -> Check {
        let m = &self.material;
        positive("material.mass", m.mass)?;
        if m.pair_style.trim().is_empty() {
            return Err(SceneError::new("material.pair_style", "is empty: give the LAMMPS pair_style arguments, e.g. \"morse 4.317\""));
        }
        if m.pair_coeff.is_empty() || m.pair_coeff.iter().any(|c| c.trim().is_empty()) {
            return Err(SceneError::new(
                "material.pair_coeff",
                "needs at least one non-empty LAMMPS pair_coeff line, e.g. [\"* * 0.0965 2.71 2.878\"]",
            ));
        }
        Ok(())
    }

    fn validate_regions(&self) -> Check {
        let r = &self.regions;
        let kind = self.lattice.kind;
        let dim = crate::lattice::Lattice::new(kind, 1.0).dim();
        // All zeros is a pure-PD scene; otherwise every axis needs atoms.
        if !self.is_pure_pd() || r.atomistic.len() != dim {
            per_axis("regions.atomistic", &r.atomistic, dim, kind)?;
        }
        per_axis("regions.cell", &r.cell, dim, kind)?;
        per_axis("regions.macro_points", &r.macro_points, dim, kind)?;
        if self.is_pure_pd() {
            if r.transition_cells != 0 || r.filter_cells != 0 {
                return Err(SceneError::new(
                    "regions.transition_cells",
                    format!(
                        "{} (with filter_cells = {}) is not accepted in a pure-PD scene (regions.atomistic = 0): set both to 0",
                        r.transition_cells, r.filter_cells
                    ),
                ));
            }
        } else if r.transition_cells == 0 {
            return Err(SceneError::new(
                "regions.transition_cells",
                "0 is not accepted: the transition zone needs at least 1 cell (a pure-PD scene sets regions.atomistic to 0 as well)",
            ));
        }
        if r.filter_cells > r.transition_cells {
            return Err(SceneError::new(
                "regions.filter_cells",
                format!(
                    "{} is more than regions.transition_cells = {}: filter cells are part of the transition zone",
                    r.filter_cells, r.transition_cells
                ),
            ));
        }
        for d in 0..dim {
            if r.atomistic[d] % r.cell[d] != 0 {
                return Err(SceneError::new(
                    "regions.atomistic",
                    format!("{} atoms along axis {d} do not tile into cells of regions.cell = {}", r.atomistic[d], r.cell[d]),
                ));
            }
        }
        match self.layout() {
            Layout::OneSided if dim != 1 => {
                Err(SceneError::new("regions.layout", format!("one_sided is for the chain only; a {kind:?} lattice accepts centered")))
            }
            Layout::OneSided => Ok(()),
            Layout::Centered => {
                for d in 0..dim {
                    let total = r.macro_points[d] * r.cell[d];
                    let inner = r.atomistic[d] + 2 * r.transition_cells * r.cell[d];
                    let margin = total as i64 - inner as i64;
                    if self.is_pure_pd() && margin % 2 == 0 {
                        continue;
                    }
                    if margin < 2 * r.cell[d] as i64 || (margin / 2) % r.cell[d] as i64 != 0 || margin % 2 != 0 {
                        return Err(SceneError::new(
                            "regions.macro_points",
                            format!(
                                "{} points × {} atoms along axis {d} leave {margin} atoms around A ∪ T ({inner} atoms): need at least one PD cell on each side and an equal whole number of cells on both",
                                r.macro_points[d], r.cell[d]
                            ),
                        ));
                    }
                }
                Ok(())
            }
        }
    }

    fn validate_initial(&self) -> Check {
        let dim = crate::lattice::Lattice::new(self.lattice.kind, 1.0).dim();
        match &self.initial {
            InitialCondition::GaussianPulse { amplitude, sigma, modulation, wavelength, cutoff, center } => {
                if !amplitude.is_finite() {
                    return Err(SceneError::new("initial.amplitude", format!("{amplitude} is not a finite number")));
                }
                if !modulation.is_finite() {
                    return Err(SceneError::new("initial.modulation", format!("{modulation} is not a finite number")));
                }
                positive("initial.sigma", *sigma)?;
                positive("initial.wavelength", *wavelength)?;
                positive("initial.cutoff", *cutoff)?;
                if let Some(c) = center {
                    if c.len() != dim || c.iter().any(|x| !x.is_finite()) {
                        return Err(SceneError::new("initial.center", format!("{c:?} is not accepted: {dim} finite coordinates (Å)")));
                    }
                }
                Ok(())
            }
            InitialCondition::Wavepacket { amplitude, width, center, wavenumber } => {
                if dim != 1 {
                    return Err(SceneError::new("initial.kind", "wavepacket is for the chain only; other lattices accept gaussian_pulse"));
                }
                if !amplitude.is_finite() || !center.is_finite() {
                    return Err(SceneError::new("initial.amplitude", "amplitude and center must be finite numbers"));
                }
                positive("initial.width", *width)?;
                positive("initial.wavenumber", *wavenumber)?;
                let kmax = std::f64::consts::PI / self.lattice.a0;
                if *wavenumber >= kmax {
                    return Err(SceneError::new(
                        "initial.wavenumber",
                        format!("{wavenumber} Å⁻¹ is not below the chain's zone edge π/a0 = {kmax:.4} Å⁻¹"),
                    ));
                }
                if self.material.analytic.is_none() {
                    return Err(SceneError::new(
                        "material.analytic",
                        "a wavepacket needs the analytic potential for the chain's dispersion relation",
                    ));
                }
                Ok(())
            }
        }
    }

    fn validate_time(&self) -> Check {
        let t = &self.time;
        positive("time.md_step", t.md_step)?;
        multiple("time.macro_step", t.macro_step, "time.md_step", t.md_step)?;
        if let Some(tr) = &t.transition {
            multiple("time.transition.r", tr.r, "time.md_step", t.md_step)?;
            multiple("time.transition.phi", tr.phi, "time.md_step", t.md_step)?;
            multiple("time.transition.s", tr.s, "time.md_step", t.md_step)?;
        }
        multiple("time.duration", t.duration, "time.md_step", t.md_step)?;
        let macro_steps = (t.duration / t.macro_step).floor() as u64;
        if let Some(p) = self.output.profiles.iter().find(|&&p| p > macro_steps) {
            return Err(SceneError::new(
                "output.profiles",
                format!("macro step {p} is after the end of the run (time.duration / time.macro_step = {macro_steps})"),
            ));
        }
        if let Some(e) = self.output.energy_interval {
            multiple("output.energy_interval", e, "time.md_step", t.md_step)?;
            if e > t.duration {
                return Err(SceneError::new(
                    "output.energy_interval",
                    format!("{e} ps is longer than the run (time.duration = {})", t.duration),
                ));
            }
        }
        if self.output.dump_every == Some(0) {
            return Err(SceneError::new("output.dump_every", "0 is not accepted: a number of MD steps ≥ 1, or leave it out for no dump"));
        }
        if let Some(r) = self.output.residual_times.iter().find(|&&r| !(r > 0.0 && r <= t.duration)) {
            return Err(SceneError::new("output.residual_times", format!("{r} ps is outside the run (0, {}]", t.duration)));
        }
        Ok(())
    }
}
