//! Per-atom data: arrays borrowed for the length of a `&mut Lammps` borrow, and gather/scatter
//! by atom id.

use std::ffi::{c_int, c_void};

use super::handle::{cstring, mpi_lock};
use super::{sys, Lammps, LammpsError, Result, Tag};

/// The local atoms' arrays, valid while the `&mut Lammps` they borrow is held (no command can
/// run, so LAMMPS cannot re-neighbour or reallocate them meanwhile).
pub struct AtomArrays<'a> {
    pub ids: &'a [Tag],
    pub types: &'a [i32],
    pub x: &'a mut [[f64; 3]],
    pub v: &'a mut [[f64; 3]],
    pub f: &'a [[f64; 3]],
}

/// Views a LAMMPS per-atom 2-D array (`double **`, rows of 3 in one contiguous block as
/// `Memory::create` allocates them) as `n` rows.
///
/// # Safety
/// `p` must be null or a LAMMPS `double **` array with at least `n` contiguous rows of 3 that
/// stays valid and unaliased by other Rust references for `'a`.
pub(super) unsafe fn rows3<'a>(p: *mut *mut f64, n: usize) -> &'a mut [[f64; 3]] {
    if n == 0 || p.is_null() || (*p).is_null() {
        return &mut [];
    }
    std::slice::from_raw_parts_mut(*p as *mut [f64; 3], n)
}

/// # Safety
/// `p` must be null or point to at least `n` valid values of `T` that live for `'a`.
pub(super) unsafe fn slice<'a, T>(p: *const T, n: usize) -> &'a [T] {
    if n == 0 || p.is_null() {
        return &[];
    }
    std::slice::from_raw_parts(p, n)
}

impl Lammps {
    fn atom_ptr(&self, name: &str) -> Result<*mut c_void> {
        let c = cstring(name)?;
        // SAFETY: valid handle and name; the pointer is only used under the caller's borrow.
        Ok(unsafe { sys::lammps_extract_atom(self.raw(), c.as_ptr()) })
    }

    /// Number of atoms owned by this process.
    pub fn nlocal(&self) -> usize {
        self.extract_setting("nlocal").max(0) as usize
    }

    /// Borrows the local atoms' ids, types, positions, velocities and forces.
    pub fn atoms(&mut self) -> Result<AtomArrays<'_>> {
        let n = self.nlocal();
        let (tag, ty, x, v, f) =
            (self.atom_ptr("id")?, self.atom_ptr("type")?, self.atom_ptr("x")?, self.atom_ptr("v")?, self.atom_ptr("f")?);
        // SAFETY: LAMMPS owns these arrays with at least nlocal entries; x, v and f are distinct
        // allocations; the returned borrow holds &mut self, so no LAMMPS call can move them.
        unsafe {
            Ok(AtomArrays {
                ids: slice(tag as *const Tag, n),
                types: slice(ty as *const i32, n),
                x: rows3(x as *mut *mut f64, n),
                v: rows3(v as *mut *mut f64, n),
                f: rows3(f as *mut *mut f64, n),
            })
        }
    }

    /// Gathers `count` doubles per atom of the per-atom quantity `name` (`x`, `v`, `f`, or a
    /// compute/fix/variable as `c_ID`, `f_ID`, `v_name`) for all atoms, ordered by atom id.
    /// Needs consecutive ids from 1 and an atom map.
    pub fn gather(&mut self, name: &str, count: usize) -> Result<Vec<f64>> {
        let c = cstring(name)?;
        let mut data = vec![0.0; count * self.natoms()];
        // SAFETY: data holds count × natoms doubles, as lammps_gather writes for type 1.
        unsafe {
            let _mpi = mpi_lock();
            sys::lammps_gather(self.raw(), c.as_ptr(), 1, count as c_int, data.as_mut_ptr() as *mut c_void)
        };
        self.check(&format!("gather {name}"))?;
        Ok(data)
    }

    /// Gathers `count` doubles per atom of `name` for the atoms `ids`, in that order.
    pub fn gather_subset(&mut self, name: &str, count: usize, ids: &[Tag]) -> Result<Vec<f64>> {
        let mut data = vec![0.0; count * ids.len()];
        self.subset(sys::lammps_gather_subset, "gather_subset", name, count, ids, &mut data)?;
        Ok(data)
    }

    /// Scatters `count` doubles per atom of `name` to the atoms `ids` (data in the same order).
    pub fn scatter_subset(&mut self, name: &str, count: usize, ids: &[Tag], data: &[f64]) -> Result<()> {
        if data.len() != count * ids.len() {
            return Err(LammpsError::Argument(format!("scatter_subset {name}: {} values for {} atoms × {count}", data.len(), ids.len())));
        }
        // LAMMPS takes a mutable pointer but only reads the data it scatters.
        self.subset(sys::lammps_scatter_subset, "scatter_subset", name, count, ids, &mut data.to_vec())
    }

    /// One `lammps_{gather,scatter}_subset` call of doubles.
    fn subset(&mut self, f: SubsetFn, what: &str, name: &str, count: usize, ids: &[Tag], data: &mut [f64]) -> Result<()> {
        let c = cstring(name)?;
        let mut ids = to_c_ids(ids)?;
        debug_assert_eq!(data.len(), count * ids.len());
        // SAFETY: ids has ndata entries and data count × ndata doubles, as both calls require.
        unsafe {
            let _mpi = mpi_lock();
            f(self.raw(), c.as_ptr(), 1, count as c_int, ids.len() as c_int, ids.as_mut_ptr(), data.as_mut_ptr() as *mut c_void)
        };
        self.check(&format!("{what} {name}"))
    }
}

type SubsetFn = unsafe extern "C" fn(*mut c_void, *const std::ffi::c_char, c_int, c_int, c_int, *mut c_int, *mut c_void);

fn to_c_ids(ids: &[Tag]) -> Result<Vec<c_int>> {
    ids.iter()
        .map(|&id| c_int::try_from(id).map_err(|_| LammpsError::Argument(format!("atom id {id} exceeds the 32-bit ids of gather/scatter"))))
        .collect()
}
