//! Region energies and the blow-up guard reduced inside LAMMPS, for runs on several ranks
//! (docs/mpi.md, "Between runs"). A gather moves every atom's x, v, ke and pe to every rank
//! (an allreduce of 8 doubles per atom: 0.3 s per stop for 10⁶ atoms on 2 ranks here); these
//! computes move one number per region and a few for the guard:
//! - E_region = Σ over the region's group of ke + pe − pe_ref, pe_ref each atom's energy in
//!   the reference state (`fix store/state 0`), so the difference is taken atom by atom, as the
//!   gathered sum takes it, before a large sum could cancel it;
//! - the guard: max and sum of each atom's distance from its reference position
//!   (`compute displace/atom` made at the reference) and the sum of its speed. A `reduce max`
//!   skips NaN (no comparison with it is true); a sum carries it. They only screen: when they
//!   flag, the caller gathers and names the atom as a serial run does, and a false alarm (|u|
//!   above the bound where no component is) costs one gather.
//!
//! Serial runs keep the gathers, which on one rank are a copy, and their figures to the bit.

use crate::lammps::{Lammps, Result};
use crate::scene::Region;

use super::{KE_COMPUTE, PE_COMPUTE};

/// The computes, made at the reference state.
pub struct Reduced {
    /// The compute of each region's energy (A, T, M), if the region has atoms.
    energies: [Option<String>; 3],
    /// The compute of A's kinetic energy, if A has atoms.
    kinetic_atomistic: Option<String>,
    bound: f64,
}

impl Reduced {
    /// Makes the guard's computes and each atom's energy above its reference: call at the
    /// reference state (after a `run 0` there, so that pe is current), before the initial
    /// condition moves the atoms; `bound` is the guard's displacement bound (Å).
    pub fn at_reference(lmp: &mut Lammps, bound: f64) -> Result<Self> {
        lmp.commands([
            format!("fix pb_pe_ref all store/state 0 c_{PE_COMPUTE}").as_str(),
            // The fix stores at the set-up of the next run, not when it is made.
            "run 0 post no",
            "compute pb_du all displace/atom",
            // pe − pe_ref first: ke added to pe would lose its digits below ulp(pe).
            format!("variable pb_e atom c_{KE_COMPUTE}+(c_{PE_COMPUTE}-f_pb_pe_ref)").as_str(),
            "variable pb_speed atom sqrt(vx*vx+vy*vy+vz*vz)",
            "compute pb_umax all reduce max c_pb_du[4]",
            "compute pb_usum all reduce sum c_pb_du[4]",
            "compute pb_vsum all reduce sum v_pb_speed",
        ])?;
        Ok(Reduced { energies: Default::default(), kinetic_atomistic: None, bound })
    }

    /// Sums the energies over the LAMMPS groups of the regions A, T, M (none: a region
    /// without atoms in LAMMPS); the groups must exist.
    pub fn sum_over(&mut self, lmp: &mut Lammps, groups: [Option<&str>; 3]) -> Result<()> {
        for (r, group) in groups.iter().enumerate() {
            if let Some(g) = group {
                let id = format!("pb_e{r}");
                lmp.command(&format!("compute {id} {g} reduce sum v_pb_e"))?;
                self.energies[r] = Some(id);
            }
        }
        if let Some(g) = groups[Region::Atomistic as usize] {
            lmp.command(&format!("compute pb_ke_a {g} reduce sum c_{KE_COMPUTE}"))?;
            self.kinetic_atomistic = Some("pb_ke_a".into());
        }
        Ok(())
    }

    /// E_A, E_T, E_M and KE_A now (eV).
    pub fn energies(&self, lmp: &mut Lammps) -> Result<([f64; 3], f64)> {
        let mut e = [0.0; 3];
        for r in [Region::Atomistic, Region::Transition, Region::Macro] {
            if let Some(id) = &self.energies[r as usize] {
                e[r as usize] = lmp.compute_scalar(id)?;
            }
        }
        let ke_a = match &self.kinetic_atomistic {
            Some(id) => lmp.compute_scalar(id)?,
            None => 0.0,
        };
        Ok((e, ke_a))
    }

    /// Whether some atom may have run away (not finite, or beyond the bound): then gather.
    pub fn flags(&self, lmp: &mut Lammps) -> Result<bool> {
        let (umax, usum, vsum) = (lmp.compute_scalar("pb_umax")?, lmp.compute_scalar("pb_usum")?, lmp.compute_scalar("pb_vsum")?);
        // Negated, so that a NaN flags too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let beyond = !(umax <= self.bound);
        Ok(beyond || !usum.is_finite() || !vsum.is_finite())
    }
}
