//! `fix external … pf/callback` driven by a Rust closure.
//!
//! LAMMPS calls [`trampoline`] at `post_force` of every step (and once at the set-up of a `run`
//! without `pre no`, with the time step number it starts from: guard on it). The closure receives the local atoms'
//! positions, velocities, total forces and the fix's own force array, which LAMMPS adds to `f`
//! after the call and never zeroes: the rows the closure set at its previous call are zeroed
//! before the next (all of them if the number of local atoms changed), so a closure that
//! loads a few atoms costs nothing for the others.

use std::any::Any;
use std::ffi::{c_int, c_void};
use std::panic::{catch_unwind, AssertUnwindSafe};

use super::atoms::{rows3, slice};
use super::handle::cstring;
use super::{sys, Lammps, LammpsError, Result, Tag};

/// What the callback may read and write at one `post_force`.
pub struct ExternalStep<'a> {
    /// LAMMPS's time step number.
    pub timestep: i64,
    /// Ids of the local atoms (all atoms in a serial run), in local order.
    pub ids: &'a [Tag],
    pub x: &'a mut [[f64; 3]],
    pub v: &'a mut [[f64; 3]],
    /// Total force on each local atom from the pair style and the fixes before this one.
    pub f: &'a [[f64; 3]],
    /// Extra force that LAMMPS adds to the atoms of the fix's group after the call.
    pub f_external: ExternalForces<'a>,
}

/// The fix's extra forces: zero except the rows set during this call.
pub struct ExternalForces<'a> {
    rows: &'a mut [[f64; 3]],
    touched: &'a mut Vec<usize>,
}

impl ExternalForces<'_> {
    /// Sets the extra force on local atom `i` (eV/Å).
    pub fn set(&mut self, i: usize, f: [f64; 3]) {
        self.rows[i] = f;
        self.touched.push(i);
    }
}

/// What a callback returns: an error stops the run at the next step boundary and comes back
/// from the command that ran it.
pub type CallbackResult = std::result::Result<(), Box<dyn std::error::Error + Send + Sync>>;

type Closure = Box<dyn FnMut(&mut ExternalStep<'_>) -> CallbackResult>;

/// A closure given to LAMMPS, at a fixed heap address for as long as the instance lives.
pub(super) struct Anchor {
    fix: String,
    handle: *mut c_void,
    closure: Closure,
    failure: Option<(i64, String)>,
    /// Rows of the fix's force array set at the last call, and the local atom count then.
    touched: Vec<usize>,
    nlocal: usize,
}

fn panic_message(p: Box<dyn Any + Send>) -> String {
    p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_else(|| "panic".into())
}

/// # Safety
/// Called by LAMMPS only, with `ptr` the `Anchor` registered for this fix (alive as long as the
/// `Lammps` that owns it) and `x`, `fext` arrays of `nlocal` rows.
unsafe extern "C" fn trampoline(ptr: *mut c_void, timestep: i64, nlocal: c_int, ids: *mut Tag, x: *mut *mut f64, fext: *mut *mut f64) {
    let anchor = &mut *(ptr as *mut Anchor);
    let n = nlocal.max(0) as usize;
    let rows = rows3(fext, n);
    if n != anchor.nlocal {
        rows.iter_mut().for_each(|r| *r = [0.0; 3]);
        anchor.nlocal = n;
    } else {
        anchor.touched.iter().for_each(|&i| rows[i] = [0.0; 3]);
    }
    anchor.touched.clear();
    if anchor.failure.is_some() {
        return;
    }
    let extract = |name: &[u8]| sys::lammps_extract_atom(anchor.handle, name.as_ptr() as *const _) as *mut *mut f64;
    let (v, f) = (extract(b"v\0"), extract(b"f\0"));
    let f_external = ExternalForces { rows, touched: &mut anchor.touched };
    let mut step = ExternalStep { timestep, ids: slice(ids, n), x: rows3(x, n), v: rows3(v, n), f: rows3(f, n), f_external };
    let outcome = catch_unwind(AssertUnwindSafe(|| (anchor.closure)(&mut step)));
    let failure = match outcome {
        Ok(Ok(())) => return,
        Ok(Err(e)) => e.to_string(),
        Err(p) => format!("panicked: {}", panic_message(p)),
    };
    anchor.failure = Some((timestep, failure));
    Lammps::force_timeout(anchor.handle);
}

impl Lammps {
    /// Makes `closure` the callback of the existing `fix <fix_id> … external pf/callback`.
    /// Replaces a closure set before for the same fix.
    pub fn set_external_callback<F>(&mut self, fix_id: &str, closure: F) -> Result<()>
    where
        F: FnMut(&mut ExternalStep<'_>) -> CallbackResult + 'static,
    {
        let id = cstring(fix_id)?;
        let mut anchor = Box::new(Anchor {
            fix: fix_id.to_string(),
            handle: self.raw(),
            closure: Box::new(closure),
            failure: None,
            touched: Vec::new(),
            nlocal: usize::MAX,
        });
        let ptr = &mut *anchor as *mut Anchor as *mut c_void;
        // SAFETY: the Box keeps the anchor at `ptr` until self is dropped (after lammps_close) or
        // the callback is replaced by a later call (which LAMMPS then uses instead). The pointer
        // is non-null: LAMMPS silently ignores a callback with a null caller pointer.
        unsafe { sys::lammps_set_fix_external_callback(self.raw(), id.as_ptr(), Some(trampoline), ptr) };
        self.check(&format!("set callback of fix {fix_id}"))?;
        self.anchors.retain(|a| a.fix != fix_id);
        self.anchors.push(anchor);
        Ok(())
    }

    /// Reports (once) a callback failure that happened during `command`.
    pub(super) fn take_callback_failure(&mut self, command: &str) -> Result<()> {
        for a in &mut self.anchors {
            if let Some((step, message)) = a.failure.take() {
                return Err(LammpsError::Callback { fix: a.fix.clone(), command: command.into(), step, message });
            }
        }
        Ok(())
    }
}
