//! Validation of a parsed scene: every failure names the field, the value and what is accepted.

use super::error::num;
use super::{InitialCondition, InterfaceKind, Layout, Scene, SceneError, SCENE_VERSION};
use crate::lattice::LatticeKind;
use crate::material::AnalyticPotential;

type Check = Result<(), SceneError>;

/// Largest domain (lattice sites) and number of samples a scene may ask for.
const MAX_SITES: f64 = 2e7;
const MAX_SAMPLES: f64 = 1e7;
/// Largest number of MD steps of a run (a week of the fastest scene here).
const MAX_STEPS: f64 = 1e10;
/// Largest analytic cutoff, in nearest-neighbour distances.
const MAX_CUTOFF_A0: f64 = 10.0;
/// Smallest pulse amplitude (Å): below it the pulse's energy, ~φ''·A² per atom, drowns in the
/// round-off of LAMMPS's per-atom energies (1e-16 of ~0.1 eV).
const MIN_AMPLITUDE: f64 = 1e-6;
/// Largest horizon (PD spacings) and stabilisation coefficient G: beyond them the bond lists
/// outgrow the machine, or the stable macro step falls below any MD step.
const MAX_HORIZON: f64 = 10.0;
const MAX_STABILIZATION: f64 = 100.0;
/// Accepted atomic masses (g/mol).
const MASS_RANGE: (f64, f64) = (1e-3, 1e6);
/// Largest nearest-neighbour distance (Å).
const MAX_A0: f64 = 20.0;
/// Largest component of a load's displacement gradient: 5 %, within the Cauchy–Born range of
/// the potentials and the MD guard's bounds.
const MAX_LOAD_GRADIENT: f64 = 0.05;

fn positive(field: &str, v: f64) -> Check {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SceneError::new(field, format!("{} is not accepted: a finite number > 0", num(v))))
    }
}

/// `x` must be k·`unit` for a whole k ≥ 1.
fn multiple(field: &str, x: f64, unit_field: &str, unit: f64) -> Check {
    positive(field, x)?;
    let k = x / unit;
    if k.round() >= 1.0 && (k - k.round()).abs() < 1e-6 {
        Ok(())
    } else {
        Err(SceneError::new(field, format!("{} is not an integer multiple of `{unit_field}` = {unit}", num(x))))
    }
}

fn per_axis(field: &str, v: &[usize], dim: usize, kind: LatticeKind) -> Check {
    if v.len() != dim {
        return Err(SceneError::new(field, format!("has {} entries; a {kind} lattice needs {dim} (one per lattice axis)", v.len())));
    }
    if let Some(z) = v.iter().find(|&&n| n == 0) {
        return Err(SceneError::new(field, format!("{z} is not accepted: every entry must be ≥ 1")));
    }
    Ok(())
}

impl Scene {
    /// Moves `output.profile_times` (ps) into `output.profiles` (macro steps), each time a whole
    /// number of macro steps within the run.
    pub(super) fn take_profile_times(&mut self) -> Check {
        const FIELD: &str = "output.profile_times";
        if self.output.profile_times.is_empty() {
            return Ok(());
        }
        for &t in &self.output.profile_times {
            multiple(FIELD, t, "time.macro_step", self.time.macro_step)?;
            if t > self.time.duration * (1.0 + 1e-12) {
                return Err(SceneError::new(
                    FIELD,
                    format!("{} ps is after the run's end, time.duration = {} ps", num(t), num(self.time.duration)),
                ));
            }
            self.output.profiles.push((t / self.time.macro_step).round() as u64);
        }
        self.output.profile_times.clear();
        self.output.profiles.sort_unstable();
        self.output.profiles.dedup();
        Ok(())
    }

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
        // LAMMPS itself crashes (SIGSEGV, not an error) on the boxes that absurd spacings make.
        if self.lattice.a0 > MAX_A0 {
            return Err(SceneError::new(
                "lattice.a0",
                format!("{} Å is not accepted: a nearest-neighbour distance of at most {MAX_A0} Å", self.lattice.a0),
            ));
        }
        self.validate_material()?;
        self.validate_read_data()?;
        self.validate_regions()?;
        self.validate_initial()?;
        self.validate_size()?;
        self.validate_peridynamics()?;
        positive("filter.gamma", self.filter.gamma)?;
        positive("filter.knot_spacing", self.filter.knot_spacing)?;
        if !(0.5..=20.0).contains(&self.filter.knot_spacing) {
            return Err(SceneError::new(
                "filter.knot_spacing",
                format!(
                    "{} is not accepted: from 0.5 to 20 PD spacings h (1.75 passes kh ≤ 0.9 and damps kh ≳ 2; closer knots follow the short waves the absorber must take, and their grid outgrows memory)",
                    self.filter.knot_spacing
                ),
            ));
        }
        self.validate_coupling()?;
        self.validate_time()?;
        self.validate_load()?;
        self.lammps.read()?;
        if self.is_pure_pd() && !self.lammps.commands.is_empty() {
            return Err(SceneError::new("lammps.commands", "a scene with no atoms runs no LAMMPS: leave the section out"));
        }
        self.defects.validate(self)?;
        if self.defects.is_empty() {
            return Ok(());
        }
        super::defects::removed_sites(self, &self.geometry()).map(drop)
    }

    /// What `baseline` and `run` need beyond a valid scene: a Bravais lattice. Diamond is for
    /// the Cauchy–Born table (`peribridge material`); a scene's sites and PD grids have no motif.
    pub fn check_runnable(&self) -> Check {
        if self.lattice.kind.is_bravais() {
            return Ok(());
        }
        Err(SceneError::new(
            "lattice.kind",
            format!(
                "{} has a two-atom motif: MD scenes and PD grids are built on Bravais lattices ({}); `peribridge material` takes this lattice",
                self.lattice.kind,
                LatticeKind::bravais_names()
            ),
        ))
    }

    fn validate_coupling(&self) -> Check {
        if self.coupling.dispersion.is_some_and(|d| d != super::Dispersion::None) {
            if self.is_pure_pd() {
                return Err(SceneError::new(
                    "coupling.dispersion",
                    "a pure-PD scene moves the state-based PD body, whose dispersion peridynamics.stabilization sets; \"mass\" and \"lines\" are the coupled run's 2-D mesh's: leave it out",
                ));
            }
            if self.lattice.kind == LatticeKind::Chain {
                return Err(SceneError::new(
                    "coupling.dispersion",
                    "\"mass\" and \"lines\" are M's 2-D mesh's (the chain's PD body corrects its dispersion with peridynamics.stabilization instead); use \"none\" or leave it out",
                ));
            }
        }
        let Some(pads) = self.coupling.pad_atoms else { return Ok(()) };
        if self.interface() != InterfaceKind::Displacement {
            return Err(SceneError::new(
                "coupling.pad_atoms",
                format!(
                    "is for coupling.interface = \"displacement\" only (this scene has \"{}\"): the other joins have no virtual atoms",
                    self.interface().name()
                ),
            ));
        }
        // The pads lie on M's first sites, so M must hold them (one-sided chain: macro_points × cell).
        let r = &self.regions;
        let m_sites = r.macro_points.first().copied().unwrap_or(0) * r.cell.first().copied().unwrap_or(0);
        if pads == 0 || pads > m_sites {
            return Err(SceneError::new(
                "coupling.pad_atoms",
                format!("{pads} is not accepted: from 1 to the {m_sites} sites of M (they are M's first sites, moved with the PD field)"),
            ));
        }
        Ok(())
    }

    /// Bounds that keep a scene inside this machine's memory before anything is allocated.
    fn validate_size(&self) -> Check {
        let r = &self.regions;
        let dim = crate::lattice::Lattice::new(self.lattice.kind, 1.0).dim();
        let mut sites: f64 = 1.0;
        for d in 0..dim {
            let along = match self.layout() {
                Layout::OneSided => (r.atomistic[d] + (r.transition_cells + r.macro_points[d]) * r.cell[d]) as f64,
                Layout::Centered | Layout::Rectangle => (r.macro_points[d] * r.cell[d]) as f64,
                Layout::Strip if d == 0 => (r.atomistic[0] + (r.transition_cells + r.macro_points[0]) * r.cell[0]) as f64,
                Layout::Strip => r.atomistic[d] as f64,
            };
            sites *= along;
        }
        if sites > MAX_SITES {
            return Err(SceneError::new(
                "regions",
                format!("the domain has {sites:.3e} lattice sites; at most {MAX_SITES:.0e} are accepted (each costs ~1 kB across LAMMPS and peribridge)"),
            ));
        }
        Ok(())
    }

    fn validate_peridynamics(&self) -> Check {
        let p = &self.peridynamics;
        if !(p.horizon.is_finite() && (1.0..=MAX_HORIZON).contains(&p.horizon)) {
            return Err(SceneError::new(
                "peridynamics.horizon",
                format!("{} is not accepted: a horizon from 1 to {MAX_HORIZON} PD spacings (in units of h = cell × a0)", num(p.horizon)),
            ));
        }
        if !(p.stabilization.is_finite() && (0.0..=MAX_STABILIZATION).contains(&p.stabilization)) {
            return Err(SceneError::new(
                "peridynamics.stabilization",
                format!("{} is not accepted: a number from 0 (no stabilisation) to {MAX_STABILIZATION}", num(p.stabilization)),
            ));
        }
        self.validate_grading()
    }

    /// `peridynamics.grading`: a coupled chain's bond join, δ = h (nearest neighbours), spacings
    /// in (0, cell] a0 that end on M's grid within its first half.
    fn validate_grading(&self) -> Check {
        let p = &self.peridynamics;
        if p.grading.is_empty() {
            return Ok(());
        }
        let field = "peridynamics.grading";
        if self.lattice.kind != LatticeKind::Chain
            || self.interface() != InterfaceKind::Bond
            || self.layout() != Layout::OneSided
            || self.is_pure_pd()
        {
            return Err(SceneError::new(
                field,
                "a graded junction is the coupled one-sided chain's, with the bond join (coupling.interface = \"bond\"), between T and M",
            ));
        }
        if p.horizon != 1.0 {
            return Err(SceneError::new(field, format!("needs peridynamics.horizon = 1 (nearest neighbours), not {}", num(p.horizon))));
        }
        let n = self.regions.cell.first().copied().unwrap_or(1) as f64;
        if let Some(s) = p.grading.iter().find(|s| !(s.is_finite() && **s > 0.0 && **s <= n)) {
            return Err(SceneError::new(field, format!("{} is not a spacing from 0 to the cell's {n} a0", num(*s))));
        }
        let end = p.grading[0] / 2.0 + p.grading.iter().sum::<f64>();
        let cells = (end - n / 2.0) / n;
        let m = self.regions.macro_points.first().copied().unwrap_or(0);
        if (cells - cells.round()).abs() > 1e-9 || cells.round() < 1.0 || 2.0 * cells.round() > m as f64 {
            return Err(SceneError::new(
                field,
                format!(
                    "the graded points end {} a0 beyond M's edge: it must be a cell centre, (j + ½) × {n} a0 with 1 ≤ j ≤ macro_points / 2 (s₀/2 + Σ s; the shipped [2, 2.5, 3, 4] ends at 12.5)",
                    num(end)
                ),
            ));
        }
        Ok(())
    }

    fn validate_material(&self) -> Check {
        let m = &self.material;
        self.validate_types()?;
        self.validate_analytic()?;
        one_command("material.pair_style", &m.pair_style)?;
        for line in &m.pair_coeff {
            one_command("material.pair_coeff", line)?;
        }
        if m.pair_style.trim().is_empty() {
            return Err(SceneError::new("material.pair_style", "is empty: give the LAMMPS pair_style arguments, e.g. \"morse 4.317\""));
        }
        if m.pair_coeff.is_empty() || m.pair_coeff.iter().any(|c| c.trim().is_empty()) {
            return Err(SceneError::new(
                "material.pair_coeff",
                "needs at least one non-empty LAMMPS pair_coeff line, e.g. [\"* * 0.0965 2.71 2.878\"]",
            ));
        }
        if self.material.cauchy_born == Some(super::CauchyBornSource::Analytic) && m.analytic.is_none() {
            return Err(SceneError::new(
                "material.cauchy_born",
                "\"analytic\" needs material.analytic; \"lammps\" fits the material to LAMMPS instead",
            ));
        }
        if m.analytic.is_some() && !self.lattice.kind.is_bravais() {
            return Err(SceneError::new(
                "material.analytic",
                format!(
                    "is for Bravais lattices ({}): the analytic Cauchy–Born sum over one site's bonds misses the {} motif's internal relaxation; leave it out and the material is fitted to LAMMPS with the motif relaxed",
                    LatticeKind::bravais_names(),
                    self.lattice.kind
                ),
            ));
        }
        if let Some(r) = m.table_range {
            if !(r.is_finite() && r > 0.0 && r <= 0.2) {
                return Err(SceneError::new("material.table_range", format!("{r} is not accepted: a strain in (0, 0.2]")));
            }
        }
        self.validate_cutoff()?;
        self.validate_potential_files()?;
        self.validate_element_map()
    }

    /// The atom types: one mass (`material.mass`), or one element and mass per type
    /// (`material.elements`, `material.masses`), and for several an ordering to place them.
    fn validate_types(&self) -> Check {
        let m = &self.material;
        let masses: Vec<(String, f64)> = match (m.mass, &m.masses) {
            (Some(_), Some(_)) => {
                return Err(SceneError::new(
                    "material.masses",
                    "is given with material.mass: one mass for a scene of one atom type, or one per type in material.masses (with material.elements), not both",
                ))
            }
            (None, None) => {
                return Err(SceneError::new(
                    "material.mass",
                    "is missing: the atomic mass (g/mol) of a scene of one atom type, or material.elements and material.masses with one entry per type",
                ))
            }
            (Some(x), None) => vec![("material.mass".into(), x)],
            (None, Some(v)) => v.iter().enumerate().map(|(i, &x)| (format!("material.masses[{i}]"), x)).collect(),
        };
        for (field, x) in &masses {
            positive(field, *x)?;
            if !(MASS_RANGE.0..=MASS_RANGE.1).contains(x) {
                return Err(SceneError::new(
                    field,
                    format!("{} g/mol is not accepted: a mass from {:e} to {:e} g/mol (metal units; beyond them the stable steps and energies leave double precision)", num(*x), MASS_RANGE.0, MASS_RANGE.1),
                ));
            }
        }
        match (&m.elements, &m.masses) {
            (Some(e), Some(v)) if e.len() != v.len() || v.is_empty() => {
                return Err(SceneError::new(
                    "material.elements",
                    format!("has {} entries and material.masses {}: one of each per LAMMPS atom type (at least one)", e.len(), v.len()),
                ))
            }
            (Some(_), None) => {
                return Err(SceneError::new("material.elements", "needs material.masses, one mass per element (in place of material.mass)"))
            }
            (None, Some(_)) => {
                return Err(SceneError::new(
                    "material.masses",
                    "needs material.elements, the element of each atom type (the dumps' element column, checked against pair_coeff)",
                ))
            }
            _ => {}
        }
        if let Some((i, e)) = m.elements.iter().flatten().enumerate().find(|(_, e)| !is_element_symbol(e)) {
            return Err(SceneError::new(
                &format!("material.elements[{i}]"),
                format!("{e:?} is not accepted: a chemical symbol, a capital letter and at most two lower-case ones (\"Ni\", \"Al\")"),
            ));
        }
        let types = self.type_count();
        match self.lattice.ordering {
            Some(o) if o.lattice() != self.lattice.kind => Err(SceneError::new(
                "lattice.ordering",
                format!("{} orders the sites of {} only; this scene's lattice.kind is {}", ordering_name(o), o.lattice(), self.lattice.kind),
            )),
            Some(o) if o.species() != types => Err(SceneError::new(
                "lattice.ordering",
                format!("{} places {} species, but the scene has {types} atom type(s): give one entry per species in material.elements and material.masses", ordering_name(o), o.species()),
            )),
            None if types > 1 => Err(SceneError::new(
                "lattice.ordering",
                format!(
                    "is missing: {types} atom types (material.masses) need an ordering to place them on the sites; accepted: {}",
                    crate::lattice::Ordering::ALL.map(|o| format!("{} ({})", ordering_name(o), o.placement())).join(", ")
                ),
            )),
            _ if types > 1 && m.analytic.is_some() => Err(SceneError::new(
                "material.analytic",
                "is one species' Cauchy–Born sum: leave it out for several atom types, and the material is fitted to LAMMPS (material.cauchy_born = \"lammps\")",
            )),
            _ => Ok(()),
        }
    }

    /// A `pair_coeff * * FILE E1 … EN` of a style that maps atom type i to element Ei must name
    /// one element per atom type (LAMMPS refuses any other count only once the run is set up),
    /// and those of `material.elements` when given.
    fn validate_element_map(&self) -> Check {
        let style = self.material.pair_style.split_whitespace().next().unwrap_or_default();
        if !maps_elements(style) {
            return Ok(());
        }
        let types = self.type_count();
        for line in &self.material.pair_coeff {
            let words: Vec<&str> = line.split_whitespace().collect();
            if words.len() < 3 || words[0] != "*" || words[1] != "*" {
                continue;
            }
            let names = &words[3..];
            if names.len() != types {
                let scene_types = match &self.material.elements {
                    Some(e) => format!("{types} (material.elements = {e:?})"),
                    None => format!("{types} (material.mass: one type)"),
                };
                return Err(SceneError::new(
                    "material.pair_coeff",
                    format!(
                        "{line:?} maps {} atom type(s) to the elements {names:?} of {}, but the scene has {scene_types}: pair_style {style} takes one element per atom type; for several, give material.elements and material.masses (one entry per type) and lattice.ordering",
                        names.len(),
                        words[2]
                    ),
                ));
            }
            if let Some(e) = self.material.elements.as_ref().filter(|e| e.iter().map(String::as_str).ne(names.iter().copied())) {
                return Err(SceneError::new(
                    "material.elements",
                    format!("{e:?} disagrees with the elements {names:?} that {line:?} gives atom types 1 to {types}: they must be the same, in the same order"),
                ));
            }
        }
        Ok(())
    }

    /// Every parameter of the analytic form is a finite number > 0 (a NaN would compare as
    /// "agreeing" with LAMMPS and poison the Cauchy–Born material).
    fn validate_analytic(&self) -> Check {
        let params: Vec<(&str, f64)> = match self.material.analytic {
            None => return Ok(()),
            Some(AnalyticPotential::Morse { d, a, r0, cutoff }) => vec![("d", d), ("a", a), ("r0", r0), ("cutoff", cutoff)],
            Some(AnalyticPotential::LennardJones { epsilon, sigma, cutoff }) => {
                vec![("epsilon", epsilon), ("sigma", sigma), ("cutoff", cutoff)]
            }
        };
        params.iter().try_for_each(|&(name, v)| positive(&format!("material.analytic.{name}"), v))?;
        // The minimum (r0, or 2^(1/6) σ) lies inside the cutoff, and the cutoff within
        // MAX_CUTOFF_A0 lattice spacings: beyond, the bond sums overflow or the form is no
        // potential of this lattice.
        let cutoff = params.last().expect("every form has a cutoff").1;
        let max = MAX_CUTOFF_A0 * self.lattice.a0;
        if cutoff > max {
            return Err(SceneError::new(
                "material.analytic.cutoff",
                format!("{} Å is not accepted: at most {MAX_CUTOFF_A0} a0 = {max} Å", num(cutoff)),
            ));
        }
        let (name, length) = params[params.len() - 2];
        if length >= cutoff {
            return Err(SceneError::new(
                &format!("material.analytic.{name}"),
                format!("{} Å is not inside the cutoff {} Å: the potential's minimum must be within its range", num(length), num(cutoff)),
            ));
        }
        Ok(())
    }

    /// The analytic form's cutoff must be the one in the `pair_style` line: it decides the
    /// lattice's bond set and equilibrium (docs/design.md section 2).
    fn validate_cutoff(&self) -> Check {
        let m = &self.material;
        let Some(analytic) = m.analytic else { return Ok(()) };
        let mut words = m.pair_style.split_whitespace();
        let style = words.next().unwrap_or_default();
        let (kind, cutoff) = match analytic {
            AnalyticPotential::Morse { cutoff, .. } => ("morse", cutoff),
            AnalyticPotential::LennardJones { cutoff, .. } => ("lj/cut", cutoff),
        };
        if style != kind {
            return Err(SceneError::new(
                "material.analytic.kind",
                format!("is the {kind} form but material.pair_style is {style:?}: they must be the same potential"),
            ));
        }
        match words.next().map(str::parse::<f64>) {
            Some(Ok(global)) if (global - cutoff).abs() > 1e-9 * global.abs().max(1.0) => Err(SceneError::new(
                "material.analytic.cutoff",
                format!("{} disagrees with the cutoff {global} of material.pair_style {:?}: the Cauchy–Born bond set must be the one LAMMPS uses", num(cutoff), m.pair_style),
            )),
            Some(Ok(_)) if cutoff <= self.lattice.a0 => Err(SceneError::new(
                "material.analytic.cutoff",
                format!("{} Å is not beyond lattice.a0 = {} Å: the lattice would have no bonds", num(cutoff), self.lattice.a0),
            )),
            Some(Ok(_)) => Ok(()),
            _ => Err(SceneError::new("material.pair_style", format!("{:?} has no global cutoff after the style name", m.pair_style))),
        }
    }

    /// Potential files named by `pair_coeff` (the styles that read one) must exist, here or in
    /// LAMMPS's potentials directory.
    /// `lattice.read_data` names a regular file LAMMPS can be given in one command, and is the
    /// reference alone (not with `relax`, which would make another).
    fn validate_read_data(&self) -> Check {
        let Some(file) = &self.lattice.read_data else { return Ok(()) };
        const FIELD: &str = "lattice.read_data";
        one_command(FIELD, file)?;
        if file.is_empty() || file.contains(['"', '\'', ' ', '\t']) {
            return Err(SceneError::new(
                FIELD,
                format!("{file:?} is not accepted: a file path without blanks or quotes (LAMMPS reads it as one word)"),
            ));
        }
        if let Err(why) = super::data_file::scan(file) {
            return Err(SceneError::new(
                FIELD,
                format!("{file:?} is refused as a LAMMPS data file: {why} (paths are relative to the working directory, as LAMMPS's are)"),
            ));
        }
        if self.lattice.relax {
            return Err(SceneError::new(FIELD, "and lattice.relax = true both make the reference: give one (relax your structure in LAMMPS and read it, or let peribridge relax the perfect lattice)"));
        }
        if self.is_pure_pd() {
            return Err(SceneError::new(FIELD, "a scene with no atoms runs no LAMMPS and has no atomistic structure: leave it out"));
        }
        Ok(())
    }

    /// Potential and table files named by `pair_coeff` (a hybrid's too) must exist, here or in
    /// LAMMPS's potentials directory, and pass [`super::read_scene_file`] before LAMMPS opens them.
    fn validate_potential_files(&self) -> Check {
        let style = self.material.pair_style.split_whitespace().next().unwrap_or_default();
        for line in &self.material.pair_coeff {
            let words: Vec<&str> = line.split_whitespace().collect();
            let Some(k) = file_word(style, &words) else { continue };
            let Some(file) = words.get(k) else {
                return Err(SceneError::new("material.pair_coeff", format!("{line:?} names no potential file (its pair style reads one)")));
            };
            let Some(path) = find_potential_file(file) else {
                return Err(SceneError::new(
                    "material.pair_coeff",
                    format!(
                        "potential file {file:?} does not exist in the working directory, in $LAMMPS_POTENTIALS or among the potentials of the LAMMPS peribridge was built with"
                    ),
                ));
            };
            if let Err(why) = super::read_scene_file(&path, super::MAX_POTENTIAL_BYTES, None) {
                return Err(SceneError::new(
                    "material.pair_coeff",
                    format!(
                        "potential file {}: {why}: a regular text file of at most {} bytes",
                        path.display(),
                        super::MAX_POTENTIAL_BYTES
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The `pair_coeff` lines as LAMMPS gets them: a potential file found in the potentials of
    /// the linked LAMMPS is named by its full path (that LAMMPS does not look there itself).
    pub fn resolved_pair_coeff(&self) -> Vec<String> {
        let style = self.material.pair_style.split_whitespace().next().unwrap_or_default();
        self.material
            .pair_coeff
            .iter()
            .map(|line| {
                let words: Vec<&str> = line.split_whitespace().collect();
                match file_word(style, &words).and_then(|k| Some((k, find_potential_file(words.get(k)?)?))) {
                    Some((k, path)) => {
                        let mut w: Vec<String> = words.iter().map(|s| s.to_string()).collect();
                        w[k] = path.display().to_string();
                        w.join(" ")
                    }
                    None => line.clone(),
                }
            })
            .collect()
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
            if !r.atomistic[d].is_multiple_of(r.cell[d]) {
                return Err(SceneError::new(
                    "regions.atomistic",
                    format!("{} atoms along axis {d} do not tile into cells of regions.cell = {}", r.atomistic[d], r.cell[d]),
                ));
            }
        }
        if r.interface_angle.is_some() && self.layout() != Layout::Strip {
            return Err(SceneError::new("regions.interface_angle", "is for layout = \"strip\" only: leave it out"));
        }
        match self.layout() {
            Layout::Strip => self.validate_strip(),
            Layout::OneSided if dim != 1 => {
                Err(SceneError::new("regions.layout", format!("one_sided is for the chain only; a {kind} lattice accepts centered")))
            }
            Layout::OneSided => Ok(()),
            Layout::Rectangle if kind != LatticeKind::Triangular => Err(SceneError::new(
                "regions.layout",
                format!("rectangle is for the triangular lattice (rows of atoms); a {kind} lattice accepts centered"),
            )),
            Layout::Rectangle | Layout::Centered => {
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

    /// The strip: the triangular lattice, one cell shape, a width across the interface of an
    /// even number (≥ 6) of cells (the seam and M's mesh wrap by whole super-lattice periods,
    /// and see each neighbour once), M's cells across it the same, and the interface angle.
    fn validate_strip(&self) -> Check {
        let r = &self.regions;
        if self.lattice.kind != LatticeKind::Triangular {
            return Err(SceneError::new(
                "regions.layout",
                format!("strip is for the triangular lattice; a {} lattice accepts centered", self.lattice.kind),
            ));
        }
        let angle = r.interface_angle.ok_or_else(|| {
            SceneError::new(
                "regions.interface_angle",
                "is required by layout = \"strip\": the interface's angle to a lattice row in degrees, a multiple of 30 from 0 to 150",
            )
        })?;
        if !(angle.is_finite() && (0.0..180.0).contains(&angle) && (angle / 30.0 - (angle / 30.0).round()).abs() < 1e-9) {
            return Err(SceneError::new(
                "regions.interface_angle",
                format!("{} is not accepted: a multiple of 30 degrees from 0 to 150", num(angle)),
            ));
        }
        if self.is_pure_pd() {
            return Err(SceneError::new(
                "regions.atomistic",
                "a strip needs atoms: [A's atoms along the normal, the strip's width in atoms], both > 0",
            ));
        }
        let c = r.cell[0];
        if r.cell[1] != c {
            return Err(SceneError::new(
                "regions.cell",
                format!("{:?} is not accepted in a strip: the same number of atoms along both axes (the super-lattice's rhombi)", r.cell),
            ));
        }
        let across = r.atomistic[1] / c;
        if across < 6 || !across.is_multiple_of(2) {
            return Err(SceneError::new(
                "regions.atomistic",
                format!("a strip {} atoms wide is {across} cells across: an even number of at least 6 cells is needed (M's mesh wraps by whole super-lattice periods)", r.atomistic[1]),
            ));
        }
        if r.macro_points[1] != across || r.macro_points[0] < 2 {
            return Err(SceneError::new(
                "regions.macro_points",
                format!(
                    "{:?} is not accepted in a strip: [M's points along the normal (at least 2), the strip's {across} cells across]",
                    r.macro_points
                ),
            ));
        }
        Ok(())
    }

    fn validate_initial(&self) -> Check {
        let dim = crate::lattice::Lattice::new(self.lattice.kind, 1.0).dim();
        match &self.initial {
            InitialCondition::GaussianPulse { amplitude, sigma, modulation, wavelength, cutoff, center } => {
                if !modulation.is_finite() {
                    return Err(SceneError::new("initial.modulation", format!("{modulation} is not a finite number")));
                }
                self.validate_amplitude("initial.amplitude", *amplitude, 1.0 + modulation.abs())?;
                self.validate_width("initial.sigma", *sigma)?;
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
                if dim != 1 && self.layout() != Layout::Strip {
                    return Err(SceneError::new(
                        "initial.kind",
                        "wavepacket is for the chain and the triangular strip (layout = \"strip\") only; other layouts accept gaussian_pulse",
                    ));
                }
                if !center.is_finite() {
                    return Err(SceneError::new("initial.center", format!("{center} is not a finite number (Å)")));
                }
                self.validate_amplitude("initial.amplitude", *amplitude, 1.0)?;
                self.validate_width("initial.width", *width)?;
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

    /// A displacement amplitude (times `peak`, the largest factor of the profile) must be non-zero
    /// (every figure is relative to E(0)) and within the blow-up guard's bound, which would
    /// otherwise stop the run at its first sample, or LAMMPS before it.
    fn validate_amplitude(&self, field: &str, amplitude: f64, peak: f64) -> Check {
        let bound = super::MAX_DISPLACEMENT * self.lattice.a0;
        if !amplitude.is_finite() || amplitude.abs() < MIN_AMPLITUDE {
            return Err(SceneError::new(
                field,
                format!("{} is not accepted: a finite displacement of at least {MIN_AMPLITUDE:e} Å in size; a smaller pulse's energy drowns in the round-off of LAMMPS's per-atom energies (amplitude 0 carries none), and ε_res and the other figures are relative to E(0)", num(amplitude)),
            ));
        }
        if amplitude.abs() * peak > bound {
            return Err(SceneError::new(
                field,
                format!(
                    "{} Å displaces atoms by up to {:.4e} Å, beyond the blow-up guard's {bound:.4} Å ({} a0)",
                    num(amplitude),
                    amplitude.abs() * peak,
                    super::MAX_DISPLACEMENT
                ),
            ));
        }
        Ok(())
    }

    /// A pulse width: at least a hundredth of a0 (a narrower one displaces one atom alone, and
    /// below ~1e-154 Å its square underflows and the profile is NaN).
    fn validate_width(&self, field: &str, width: f64) -> Check {
        positive(field, width)?;
        let min = 0.01 * self.lattice.a0;
        if width < min {
            return Err(SceneError::new(field, format!("{} Å is not accepted: a width of at least 0.01 a0 = {min} Å", num(width))));
        }
        Ok(())
    }

    /// `[load]`: H a dim × dim matrix of finite components within ±5 %, τ a positive time; a
    /// pure-PD scene has no load.
    fn validate_load(&self) -> Check {
        let Some(load) = &self.load else { return Ok(()) };
        if self.is_pure_pd() {
            return Err(SceneError::new("load", "a pure-PD scene takes no load (the coupled run and the baseline do): leave [load] out"));
        }
        let dim = crate::lattice::Lattice::new(self.lattice.kind, self.lattice.a0).dim();
        let square = load.gradient.len() == dim && load.gradient.iter().all(|r| r.len() == dim);
        if !square {
            return Err(SceneError::new(
                "load.gradient",
                format!("{:?} is not accepted: {dim} rows of {dim} numbers (H_ij, row i the displacement's component, column j the axis; the lattice is {dim}-D)", load.gradient),
            ));
        }
        if let Some(h) = load.gradient.iter().flatten().find(|h| !h.is_finite() || h.abs() > MAX_LOAD_GRADIENT) {
            return Err(SceneError::new(
                "load.gradient",
                format!("{} is not accepted: every component finite and within ±{MAX_LOAD_GRADIENT} (a strain of 5 % at most)", num(*h)),
            ));
        }
        // Geometry::outer_cells finds the boundary of a box of cells: the chain's ends and the
        // paper's rectangle; the parallelogram's slanted edges, the strip's periodic axis and the
        // 3-D blocks' lattice-aligned faces it would miss in part.
        let boxed = match dim {
            1 => true,
            2 => self.layout() == Layout::Rectangle,
            _ => false,
        };
        if !boxed {
            return Err(SceneError::new(
                "load",
                format!(
                    "a load acts on the chain's ends or the 2-D rectangle's edges (regions.layout = \"rectangle\"); this {dim}-D scene's layout \"{}\" has a boundary the load would hold only in part: leave [load] out",
                    serde_json::to_value(self.layout()).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
                ),
            ));
        }
        positive("load.ramp", load.ramp)?;
        if load.ramp < 10.0 * self.time.macro_step {
            return Err(SceneError::new(
                "load.ramp",
                format!("{} ps is not accepted: at least 10 macro steps, {} ps (a shorter ramp is a jerk, whose waves the ramp is there to avoid)", num(load.ramp), num(10.0 * self.time.macro_step)),
            ));
        }
        if let Some(g) = load.damping {
            positive("load.damping", g)?;
            if g * self.time.macro_step > 0.5 {
                return Err(SceneError::new(
                    "load.damping",
                    format!(
                        "{} ps⁻¹ is not accepted: at most 0.5/Δt_m = {} ps⁻¹ (M's points are damped once per macro step)",
                        num(g),
                        num(0.5 / self.time.macro_step)
                    ),
                ));
            }
        }
        Ok(())
    }

    fn validate_time(&self) -> Check {
        let t = &self.time;
        positive("time.md_step", t.md_step)?;
        multiple("time.macro_step", t.macro_step, "time.md_step", t.md_step)?;
        if let Some(tr) = &t.transition {
            multiple("time.transition.r", tr.r, "time.md_step", t.md_step)?;
            multiple("time.transition.phi", tr.phi, "time.md_step", t.md_step)?;
            multiple("time.transition.s", tr.s, "time.md_step", t.md_step)?;
            for (name, dt) in [("r", tr.r), ("phi", tr.phi), ("s", tr.s)] {
                if dt > t.macro_step * (1.0 + 1e-9) {
                    return Err(SceneError::new(
                        &format!("time.transition.{name}"),
                        format!(
                            "{} ps is longer than time.macro_step = {} ps: the cells' steps lie between the MD step and the macro step",
                            num(dt),
                            t.macro_step
                        ),
                    ));
                }
            }
            // The zone projects every 8 MD steps and damps (absorber) every 16, when Gear's
            // variables must all sit at a corrected point.
            let k = [tr.phi, tr.s].map(|dt| (dt / t.md_step).round() as u64);
            if tr.integrator == super::TransitionIntegrator::Gear && k.iter().any(|k| 8 % k != 0) {
                return Err(SceneError::new(
                    "time.transition",
                    format!("phi = {} and s = {} ps with integrator = \"gear\": each must be 1, 2, 4 or 8 MD steps (the projection acts every 8, the absorber every 16)", tr.phi, tr.s),
                ));
            }
        }
        multiple("time.duration", t.duration, "time.md_step", t.md_step)?;
        let steps = t.duration / t.md_step;
        if steps > MAX_STEPS {
            return Err(SceneError::new(
                "time.duration",
                format!("{} ps is {steps:.3e} MD steps of time.md_step = {} ps; at most {MAX_STEPS:.0e}", t.duration, t.md_step),
            ));
        }
        let macro_steps = (t.duration / t.macro_step).floor() as u64;
        if let Some(p) = self.output.profiles.iter().find(|&&p| p > macro_steps) {
            return Err(SceneError::new(
                "output.profiles",
                format!("macro step {p} is after the end of the run (time.duration / time.macro_step = {macro_steps})"),
            ));
        }
        let every = self.output.energy_interval.unwrap_or(100.0 * t.md_step);
        if t.duration / every > MAX_SAMPLES {
            return Err(SceneError::new(
                "output.energy_interval",
                format!(
                    "{every} ps gives {:.3e} energy samples over time.duration = {}; at most {MAX_SAMPLES:.0e}",
                    t.duration / every,
                    t.duration
                ),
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
        if let Some(c) = self.output.checkpoint_interval {
            multiple("output.checkpoint_interval", c, "time.md_step", t.md_step)?;
        }
        if self.output.dump_every == Some(0) {
            return Err(SceneError::new("output.dump_every", "0 is not accepted: a number of MD steps ≥ 1, or leave it out for no dump"));
        }
        if let Some(k) = self.output.dump_every.filter(|&k| k > i32::MAX as u64) {
            return Err(SceneError::new(
                "output.dump_every",
                format!("{k} is not accepted: at most 2147483647 MD steps (LAMMPS's integer)"),
            ));
        }
        if let Some(r) = self.output.residual_times.iter().find(|&&r| !(r > 0.0 && r <= t.duration)) {
            return Err(SceneError::new("output.residual_times", format!("{r} ps is outside the run (0, {}]", t.duration)));
        }
        Ok(())
    }
}

/// A field that holds one LAMMPS command's arguments must hold exactly that: LAMMPS reads a line
/// break as the end of the command (and what follows as the next one, `shell` included), `&` at
/// a line's end as a continuation, `$` as a variable substitution that can expand to anything,
/// `#` as a comment that silently drops the rest, and `"""` as a quote that may span lines.
pub(crate) fn one_command(field: &str, s: &str) -> Check {
    for (n, (i, c)) in s.char_indices().enumerate() {
        let (what, would) = match c {
            '&' => (format!("{c:?}"), "continue the command onto another line"),
            '$' => (format!("{c:?}"), "substitute a LAMMPS variable"),
            '#' => (format!("{c:?}"), "start a comment that drops the rest"),
            '"' if s[i..].starts_with("\"\"\"") => ("a triple quote".to_string(), "quote across lines"),
            _ if c.is_control() || c == '\u{2028}' || c == '\u{2029}' => {
                (format!("the line break or control character {c:?}"), "end the command and start another")
            }
            // LAMMPS turns zero-width and other Unicode blanks into spaces and curly quotes into
            // ASCII ones (utils::utf8_subst) after peribridge has read the words.
            _ if !c.is_ascii() => (format!("the non-ASCII character {c:?}"), "be read by LAMMPS as a blank, a quote or another word"),
            _ => continue,
        };
        return Err(SceneError::new(
            field,
            format!("{s:?} is not accepted: it holds the arguments of one LAMMPS command, and {what} at character {} would {would}", n + 1),
        ));
    }
    Ok(())
}

/// Whether `pair_coeff * * FILE E1 … EN` of `style` maps atom type i to the file's element Ei
/// (an accelerator suffix such as `/opt` or `/omp` aside).
fn maps_elements(style: &str) -> bool {
    let base = ["/opt", "/omp", "/gpu", "/kk", "/intel"].iter().fold(style, |s, suffix| s.strip_suffix(suffix).unwrap_or(s));
    ["eam/alloy", "eam/fs", "eam/he", "adp", "sw", "tersoff", "tersoff/mod", "tersoff/mod/c"].contains(&base)
}

/// A chemical symbol: a capital letter and at most two lower-case ones.
fn is_element_symbol(e: &str) -> bool {
    let mut c = e.chars();
    c.next().is_some_and(|f| f.is_ascii_uppercase()) && e.len() <= 3 && c.all(|l| l.is_ascii_lowercase())
}

fn ordering_name(o: crate::lattice::Ordering) -> String {
    format!("\"{o}\"")
}

/// Whether `pair_style` reads a potential (or table) file named by the third word of `pair_coeff`.
fn reads_potential_file(style: &str) -> bool {
    let base = style.split('/').next().unwrap_or_default();
    ["eam", "tersoff", "sw", "meam", "bop", "comb", "extep", "polymorphic", "adp", "edip", "table"].contains(&base)
}

/// Which word of the `pair_coeff` line `words` under `pair_style` `style` names a file: the
/// third, or a hybrid's sub-style's first argument, the fourth.
fn file_word(style: &str, words: &[&str]) -> Option<usize> {
    match style.split('/').next() {
        Some("hybrid") => words.get(2).is_some_and(|sub| reads_potential_file(sub)).then_some(3),
        _ => reads_potential_file(style).then_some(2),
    }
}

/// The first of [`potential_dirs`] where `file` is (of whatever kind: a FIFO is found, and
/// then refused).
fn find_potential_file(file: &str) -> Option<std::path::PathBuf> {
    potential_dirs().into_iter().map(|d| d.join(file)).find(|p| std::fs::metadata(p).is_ok())
}

/// Where LAMMPS looks for potential files: the working directory, `LAMMPS_POTENTIALS`, and the
/// potentials of the LAMMPS this build links.
fn potential_dirs() -> Vec<std::path::PathBuf> {
    let mut dirs = vec![std::path::PathBuf::from(".")];
    if let Some(d) = std::env::var_os("LAMMPS_POTENTIALS") {
        dirs.push(d.into());
    }
    let built = env!("PERIBRIDGE_LAMMPS_POTENTIALS");
    if !built.is_empty() {
        dirs.push(built.into());
    }
    dirs
}
