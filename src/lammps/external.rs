//! `fix external … pf/callback` driven by a Rust closure.
//!
//! LAMMPS calls [`trampoline`] at `post_force` of every step (and once at the set-up of a `run`
//! without `pre no`, with the time step number it starts from: guard on it). The closure receives
//! the local atoms' positions, velocities and total forces, all writable. A force it adds to `f`
//! acts in this step: `fix nve`'s second half kick comes after `post_force`, and LAMMPS clears
//! `f` before the next step's force computation.
//!
//! A callback is either a `'static` closure the instance keeps ([`Lammps::callback_fix`]) or a
//! step lent for the commands of one call ([`Lammps::lent_callback_fix`],
//! [`Lammps::with_step`]): the caller keeps its state and hands LAMMPS `&mut` access to it only
//! while LAMMPS runs, so no shared ownership is needed between the callback and the code that
//! reads the state between runs.
//!
//! The fix's own force array (`fexternal`, which LAMMPS adds to its group's atoms every
//! `Napply` steps by a loop over all local atoms) is not used: [`Lammps::callback_fix`] makes
//! the fix with an `Napply` no run reaches, so that the loop costs nothing, and the trampoline
//! keeps the array zero for fixes made otherwise.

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
    /// Total force on each local atom from the pair style and the fixes before this one (eV/Å);
    /// what the closure adds acts on the atom in this step only.
    pub f: &'a mut [[f64; 3]],
}

/// `Napply` of the fixes [`Lammps::callback_fix`] makes: LAMMPS adds the fix's (zero) force
/// array only at multiples of it, and a run never gets there but at step 0.
const APPLY_NEVER: i64 = 2_000_000_000;

/// What a callback returns: an error stops the run at the next step boundary and comes back
/// from the command that ran it.
pub type CallbackResult = std::result::Result<(), Box<dyn std::error::Error + Send + Sync>>;

type Closure = Box<dyn FnMut(&mut ExternalStep<'_>) -> CallbackResult>;

/// A step lent by [`Lammps::with_step`], its lifetime erased: valid only while that call runs.
type LentStep = *mut (dyn FnMut(&mut ExternalStep<'_>) -> CallbackResult + 'static);

/// What LAMMPS's callback calls.
enum Hook {
    Owned(Closure),
    /// The step lent for the current call, if any.
    Lent(Option<LentStep>),
}

/// A callback given to LAMMPS, at a fixed heap address for as long as the instance lives.
pub(super) struct Anchor {
    fix: String,
    handle: *mut c_void,
    hook: Hook,
    failure: Option<(i64, String)>,
    /// The local atom count at the last call (the fix's force array is zeroed when it changes).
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
    if n != anchor.nlocal {
        // Rows LAMMPS grew need not be zero, and it may add them at step 0.
        rows3(fext, n).iter_mut().for_each(|r| *r = [0.0; 3]);
        anchor.nlocal = n;
    }
    if anchor.failure.is_some() {
        return;
    }
    let extract = |name: &[u8]| sys::lammps_extract_atom(anchor.handle, name.as_ptr() as *const _) as *mut *mut f64;
    let (v, f) = (extract(b"v\0"), extract(b"f\0"));
    let mut step = ExternalStep { timestep, ids: slice(ids, n), x: rows3(x, n), v: rows3(v, n), f: rows3(f, n) };
    let fix = &anchor.fix;
    let outcome = catch_unwind(AssertUnwindSafe(|| match &mut anchor.hook {
        Hook::Owned(closure) => closure(&mut step),
        // SAFETY: a lent step is set only for the duration of `with_step`, which holds its
        // `&mut` borrow (the pointee outlives the call) and clears it before returning.
        Hook::Lent(Some(lent)) => (**lent)(&mut step),
        Hook::Lent(None) => Err(format!("fix {fix} ran with no step lent to it (a LAMMPS run outside `with_step`)").into()),
    }));
    let failure = match outcome {
        Ok(Ok(())) => return,
        Ok(Err(e)) => e.to_string(),
        Err(p) => format!("panicked: {}", panic_message(p)),
    };
    anchor.failure = Some((timestep, failure));
    Lammps::force_timeout(anchor.handle);
}

impl Lammps {
    /// Makes `fix <fix_id> <group> external pf/callback` with `closure` as its callback, called
    /// at every step; the closure adds its forces to [`ExternalStep::f`] (the fix's own force
    /// array is never applied, which spares LAMMPS a loop over all local atoms per step).
    pub fn callback_fix<F>(&mut self, fix_id: &str, group: &str, closure: F) -> Result<()>
    where
        F: FnMut(&mut ExternalStep<'_>) -> CallbackResult + 'static,
    {
        self.command(&format!("fix {fix_id} {group} external pf/callback 1 {APPLY_NEVER}"))?;
        self.set_external_callback(fix_id, closure)
    }

    /// Makes `fix <fix_id> <group> external pf/callback` whose callback is the step lent to it
    /// by [`with_step`](Self::with_step) for the commands of that call; a run outside one fails
    /// with a message naming the fix.
    pub fn lent_callback_fix(&mut self, fix_id: &str, group: &str) -> Result<()> {
        self.command(&format!("fix {fix_id} {group} external pf/callback 1 {APPLY_NEVER}"))?;
        self.anchor(fix_id, Hook::Lent(None))
    }

    /// Runs `body` on this instance with `step` as the callback of the lent fix `fix_id`
    /// ([`lent_callback_fix`](Self::lent_callback_fix)): every LAMMPS command `body` issues
    /// that reaches the fix calls `step`, which may borrow the caller's state mutably.
    pub fn with_step<R>(
        &mut self,
        fix_id: &str,
        step: &mut dyn FnMut(&mut ExternalStep<'_>) -> CallbackResult,
        body: impl FnOnce(&mut Lammps) -> R,
    ) -> Result<R> {
        let Some(anchor) = self.anchors.iter_mut().find(|a| a.fix == fix_id) else {
            return Err(LammpsError::Argument(format!("no fix {fix_id} takes a lent step")));
        };
        let Hook::Lent(slot) = &mut anchor.hook else {
            return Err(LammpsError::Argument(format!("fix {fix_id} has a closure of its own, not a lent step")));
        };
        let short: *mut (dyn FnMut(&mut ExternalStep<'_>) -> CallbackResult + '_) = step;
        // SAFETY: only the lifetime is erased; `Lending` clears the pointer before this
        // function returns or unwinds, while `step`'s borrow is still held.
        let lent: LentStep = unsafe { std::mem::transmute(short) };
        let previous = slot.replace(lent);
        let lending = Lending { lmp: self, fix: fix_id, previous };
        Ok(body(&mut *lending.lmp))
    }

    /// Makes `closure` the callback of the existing `fix <fix_id> … external pf/callback`.
    /// Replaces a closure set before for the same fix.
    pub fn set_external_callback<F>(&mut self, fix_id: &str, closure: F) -> Result<()>
    where
        F: FnMut(&mut ExternalStep<'_>) -> CallbackResult + 'static,
    {
        self.anchor(fix_id, Hook::Owned(Box::new(closure)))
    }

    fn anchor(&mut self, fix_id: &str, hook: Hook) -> Result<()> {
        let id = cstring(fix_id)?;
        let mut anchor = Box::new(Anchor { fix: fix_id.to_string(), handle: self.raw(), hook, failure: None, nlocal: usize::MAX });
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

/// Puts a lent fix's previous step back when [`Lammps::with_step`] ends (or unwinds).
struct Lending<'a> {
    lmp: &'a mut Lammps,
    fix: &'a str,
    previous: Option<LentStep>,
}

impl Drop for Lending<'_> {
    fn drop(&mut self) {
        for a in self.lmp.anchors.iter_mut().filter(|a| a.fix == self.fix) {
            if let Hook::Lent(slot) = &mut a.hook {
                *slot = self.previous;
            }
        }
    }
}
