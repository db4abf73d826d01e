//! peribridge's own MPI calls, on LAMMPS's communicator (docs/mpi.md): the point-to-point
//! messages of the coupled step and the agreements of the run loop under `mpirun`. They go
//! through `mpi_shim.c`, which build.rs compiles against the mpi.h of the MPI that LAMMPS links
//! (the mpich wheel's for the wheel's LAMMPS, `mpicc`'s for a user's build), so both sides use
//! one libmpi. [`Lammps::world`] checks that: a shim whose MPI LAMMPS did not initialise, or
//! that sees another rank or size than LAMMPS, is refused with a message, not used.
//!
//! A world of one rank makes no MPI call at all, so serial runs (and tests on many threads)
//! never enter MPI from Rust. Under `mpirun`, MPI is initialised single-threaded by LAMMPS:
//! a [`World`] is not `Send`, so only the thread that drives LAMMPS can use it.

use std::ffi::c_int;
use std::marker::PhantomData;

use super::{sys, Lammps, LammpsError, Result};

#[cfg(peribridge_mpi)]
mod ffi {
    use std::ffi::{c_char, c_int};
    extern "C" {
        pub fn pb_mpi_state(initialised: *mut c_int, world: *mut c_int) -> c_int;
        pub fn pb_mpi_rank_size(comm: c_int, rank: *mut c_int, size: *mut c_int) -> c_int;
        pub fn pb_mpi_send(comm: c_int, buf: *const f64, n: c_int, dest: c_int, tag: c_int) -> c_int;
        pub fn pb_mpi_probe(comm: c_int, source: c_int, tag: c_int, n: *mut c_int) -> c_int;
        pub fn pb_mpi_recv(comm: c_int, buf: *mut f64, n: c_int, source: c_int, tag: c_int) -> c_int;
        pub fn pb_mpi_any(comm: c_int, flag: c_int, out: *mut c_int) -> c_int;
        pub fn pb_mpi_bcast_bytes(comm: c_int, buf: *mut c_char, n: c_int) -> c_int;
        pub fn pb_mpi_library(buf: *mut c_char, len: c_int) -> c_int;
        pub fn pb_mpi_start(control: *mut c_int, rank: *mut c_int, size: *mut c_int) -> c_int;
        pub fn pb_mpi_finish(control: c_int, input: *const c_int, out: *mut c_int, n: c_int, timeout: f64) -> c_int;
        pub fn pb_mpi_abort(code: c_int) -> c_int;
    }
}

/// peribridge's own communicator under a launcher (a duplicate of MPI_COMM_WORLD: its
/// agreements never meet LAMMPS's collectives), and whether this process has passed the gate.
#[cfg(peribridge_mpi)]
static CONTROL: std::sync::OnceLock<(c_int, usize)> = std::sync::OnceLock::new();
static GATED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Seconds a failing rank waits at the end for the others before it ends the job: the others
/// are then inside a LAMMPS collective it will never enter. Ranks that end together (a refusal
/// every rank makes, a blow-up rank 0 sends with the step's replies) never wait this long.
const FINISH_TIMEOUT: f64 = 20.0;

/// Starts MPI under a launcher of `size` ranks, before anything else (LAMMPS then finds it
/// initialised), and checks that it is the launcher's job: an `mpirun` of another MPI starts
/// N singletons, which would each run the whole command.
pub fn start(rank: usize, size: usize) -> Result<()> {
    #[cfg(peribridge_mpi)]
    {
        let (mut control, mut r, mut n) = (0, 0, 0);
        // SAFETY: initialises MPI once, on the main thread, before any LAMMPS call.
        mpi_result("MPI_Init_thread", unsafe { ffi::pb_mpi_start(&mut control, &mut r, &mut n) })?;
        let _ = CONTROL.set((control, r as usize));
        // Every rank past MPI_Init has attached to its node's segment, whose name can then go
        // (MPICH leaves it in /dev/shm otherwise, after a kill too).
        let mut any = 0;
        // SAFETY: one int in, one out, on peribridge's own communicator.
        mpi_result("MPI_Allreduce", unsafe { ffi::pb_mpi_any(control, 0, &mut any) })?;
        super::handle::unlink_mpich_segment();
        if (r as usize, n as usize) != (rank, size) {
            return Err(LammpsError::Mpi(format!(
                "the launcher's environment (PMI_RANK/PMI_SIZE, OMPI_COMM_WORLD_*, PMIX_RANK) says rank {rank} of {size}, but MPI sees rank {r} of {n}: this mpirun belongs to another MPI than the one LAMMPS links ({}), or those variables are left from another job; start peribridge with that MPI's mpirun (for the wheel's LAMMPS, .venv/bin/mpirun)",
                shim_view(control).library
            )));
        }
        Ok(())
    }
    #[cfg(not(peribridge_mpi))]
    Err(LammpsError::Mpi(format!(
        "the launcher started rank {rank} of {size}, but this peribridge was built without an MPI (build.rs found no mpicc): rebuild it with MPICC naming LAMMPS's mpicc"
    )))
}

/// The ranks' agreement before the first LAMMPS instance opens (or at the end, for a process
/// that opened none): whether any rank has `left` by then — failed, or ended without LAMMPS.
/// Every process passes it once, so a rank that stops early (a refusal only rank 0 can make:
/// its run directory; a resume rank 0 only puts in place) stops the others at their LAMMPS
/// open instead of leaving them in its collectives.
pub(super) fn gate(left: bool) -> Result<bool> {
    if GATED.swap(true, std::sync::atomic::Ordering::SeqCst) {
        return Ok(false);
    }
    #[cfg(peribridge_mpi)]
    if let Some(&(control, _)) = CONTROL.get() {
        let mut out = 0;
        // SAFETY: one int in, one out, on peribridge's own communicator.
        mpi_result("MPI_Allreduce", unsafe { ffi::pb_mpi_any(control, left as c_int, &mut out) })?;
        return Ok(out != 0);
    }
    Ok(false)
}

/// Rank 0's `verdict` on every rank, before any LAMMPS opens (every process of a launched job
/// must call it at the same point; without a launcher, `verdict`): the other ranks follow a
/// decision only rank 0 can make from the file system, instead of making it again later and
/// racing rank 0's own moves (a resume rank 0 puts in place rather than continues).
pub fn rank0s_verdict(verdict: bool) -> Result<bool> {
    #[cfg(peribridge_mpi)]
    if let Some(&(control, _)) = CONTROL.get() {
        let mut byte = [verdict as u8];
        // SAFETY: one byte, on peribridge's own communicator.
        mpi_result("MPI_Bcast", unsafe { ffi::pb_mpi_bcast_bytes(control, byte.as_mut_ptr() as *mut _, 1) })?;
        return Ok(byte[0] != 0);
    }
    Ok(verdict)
}

/// How a job ends, as the ranks agreed at the end of `main`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ending {
    /// The job's exit code: the largest over the ranks.
    pub code: u8,
    /// Whether rank 0 has its own message to say; whether another rank has one.
    pub rank0_speaks: bool,
    pub others_speak: bool,
}

/// Agrees how the job ends: this rank's exit `code`, and whether it has a message of its own
/// to say (`speaks`: not only "another rank stopped"). A failing rank whose partners do not
/// come within `FINISH_TIMEOUT` calls `last_words` (its message must not be lost) and ends
/// the job. Without a launcher: `code`, and this rank speaks.
pub fn finish(code: u8, speaks: bool, last_words: impl FnOnce()) -> Ending {
    let alone = Ending { code, rank0_speaks: speaks, others_speak: false };
    // A process that gets here without having opened LAMMPS will not open it with the others.
    let _ = gate(true);
    #[cfg(peribridge_mpi)]
    if let Some(&(control, rank)) = CONTROL.get() {
        let input = [code as c_int, (rank == 0 && speaks) as c_int, (rank != 0 && speaks) as c_int];
        let mut out = [0 as c_int; 3];
        // SAFETY: three ints in, three out, on peribridge's own communicator; MPI is still up.
        match unsafe { ffi::pb_mpi_finish(control, input.as_ptr(), out.as_mut_ptr(), 3, FINISH_TIMEOUT) } {
            0 => return Ending { code: out[0].clamp(0, 255) as u8, rank0_speaks: out[1] != 0, others_speak: out[2] != 0 },
            1 => {
                last_words();
                // SAFETY: ends the whole job; nothing of this process runs after it.
                unsafe { ffi::pb_mpi_abort(code as c_int) };
            }
            _ => {}
        }
    }
    let _ = last_words;
    alone
}

/// What peribridge's MPI says of itself and of LAMMPS's communicator.
#[derive(Debug, Clone, PartialEq)]
pub struct ShimView {
    /// Whether the shim's MPI is initialised (LAMMPS initialised its own MPI when it opened).
    pub initialised: bool,
    /// The shim's MPI_COMM_WORLD as a Fortran handle.
    pub world: i32,
    /// Rank and size of LAMMPS's communicator as the shim sees it (when initialised).
    pub rank_size: Option<(usize, usize)>,
    /// `MPI_Get_library_version`, first line.
    pub library: String,
}

/// Checks that the shim's MPI is LAMMPS's: LAMMPS runs rank `rank` of `size` on the
/// communicator `comm` (a Fortran handle, its MPI_COMM_WORLD when opened by peribridge).
pub fn check_same_mpi(view: &ShimView, comm: i32, rank: usize, size: usize) -> Result<()> {
    let mismatch = |what: String| {
        Err(LammpsError::Mpi(format!(
            "{what}: peribridge was built against another MPI ({}) than the one LAMMPS links; rebuild it with MPICC naming LAMMPS's mpicc (or, for the wheel's LAMMPS, with scripts/setup.sh)",
            view.library
        )))
    };
    if !view.initialised {
        return mismatch(format!("LAMMPS runs on {size} ranks, but peribridge's MPI is not initialised"));
    }
    if view.world != comm {
        return mismatch(format!("LAMMPS's communicator is the handle {comm}, peribridge's MPI_COMM_WORLD is {}", view.world));
    }
    match view.rank_size {
        Some(rs) if rs == (rank, size) => Ok(()),
        other => mismatch(format!("LAMMPS runs rank {rank} of {size}, peribridge's MPI sees {other:?} (rank, size)")),
    }
}

/// The ranks of one LAMMPS instance's communicator (its `world`).
pub struct World {
    comm: c_int,
    rank: usize,
    size: usize,
    /// Not `Send`: MPI is initialised single-threaded.
    _thread: PhantomData<*const ()>,
}

/// An MPI call's return code as a result.
#[cfg(peribridge_mpi)]
fn mpi_result(call: &str, code: c_int) -> Result<()> {
    match code {
        0 => Ok(()),
        -1 => Err(LammpsError::Mpi(format!("{call}: MPI is not initialised (or already finalised)"))),
        e => Err(LammpsError::Mpi(format!("{call} failed with MPI error code {e}"))),
    }
}

#[cfg(peribridge_mpi)]
fn shim_view(comm: c_int) -> ShimView {
    let (mut init, mut world, mut rank, mut size) = (0, 0, 0, 0);
    let mut buf = vec![0u8; 512];
    // SAFETY: the shim writes the two ints, the rank and size, and at most buf.len() bytes of
    // the NUL-terminated version string; it calls nothing of MPI's but the queries that are
    // allowed before MPI_Init when MPI is not initialised.
    let (rank_size, code) = unsafe {
        ffi::pb_mpi_state(&mut init, &mut world);
        let rs = (init != 0 && ffi::pb_mpi_rank_size(comm, &mut rank, &mut size) == 0).then_some((rank as usize, size as usize));
        (rs, ffi::pb_mpi_library(buf.as_mut_ptr() as *mut _, buf.len() as c_int))
    };
    let library = if code == 0 {
        let text = std::ffi::CStr::from_bytes_until_nul(&buf).map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        text.lines().next().unwrap_or("").trim().to_string()
    } else {
        "an unknown MPI".into()
    };
    ShimView { initialised: init != 0, world, rank_size, library }
}

impl Lammps {
    /// The ranks this instance runs on, checked to be the same MPI as peribridge's own calls.
    pub fn world(&self) -> Result<World> {
        let (rank, size) = (self.extract_setting("world_rank").max(0) as usize, self.extract_setting("world_size").max(1) as usize);
        // SAFETY: valid handle; LAMMPS returns its world as a Fortran handle, or -1 without MPI.
        let comm = unsafe { sys::lammps_get_mpi_comm(self.raw()) };
        if size == 1 {
            return Ok(World { comm, rank: 0, size: 1, _thread: PhantomData });
        }
        #[cfg(peribridge_mpi)]
        {
            check_same_mpi(&shim_view(comm), comm, rank, size)?;
            Ok(World { comm, rank, size, _thread: PhantomData })
        }
        #[cfg(not(peribridge_mpi))]
        Err(LammpsError::Mpi(format!(
            "LAMMPS runs rank {rank} of {size}, but this peribridge was built without an MPI (build.rs found no mpicc): rebuild it with MPICC naming LAMMPS's mpicc"
        )))
    }
}

impl World {
    pub fn size(&self) -> usize {
        self.size
    }

    /// Rank 0: the one that writes, speaks, and owns the coupled run's continuum.
    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    /// The logical or of `flag` over the ranks (an agreement: every rank must call it).
    pub fn any(&self, flag: bool) -> Result<bool> {
        if self.size == 1 {
            return Ok(flag);
        }
        self.any_mpi(flag)
    }

    /// Sends `data` to rank `to` (blocking until MPI has taken the buffer).
    pub fn send(&self, to: usize, tag: i32, data: &[f64]) -> Result<()> {
        self.check_peer(to)?;
        self.send_mpi(to, tag, data)
    }

    /// The next message from rank `from` with `tag`, whatever its length.
    pub fn receive(&self, from: usize, tag: i32) -> Result<Vec<f64>> {
        self.check_peer(from)?;
        self.receive_mpi(from, tag)
    }

    /// Rank 0's `value` on every rank (every rank must call it): its length, then its JSON.
    pub fn broadcast_json<T: serde::Serialize + serde::de::DeserializeOwned>(&self, value: T) -> Result<T> {
        if self.size == 1 {
            return Ok(value);
        }
        let bad = |e: serde_json::Error| LammpsError::Argument(format!("a broadcast value: {e}"));
        let mut bytes = serde_json::to_vec(&value).map_err(bad)?;
        let mut n = (bytes.len() as u64).to_le_bytes();
        self.broadcast_mpi(&mut n)?;
        bytes.resize(u64::from_le_bytes(n) as usize, 0);
        self.broadcast_mpi(&mut bytes)?;
        serde_json::from_slice(&bytes).map_err(bad)
    }

    fn check_peer(&self, peer: usize) -> Result<()> {
        if peer >= self.size || peer == self.rank {
            return Err(LammpsError::Argument(format!("rank {} cannot message rank {peer} of {}", self.rank, self.size)));
        }
        Ok(())
    }
}

#[cfg(peribridge_mpi)]
impl World {
    fn any_mpi(&self, flag: bool) -> Result<bool> {
        let mut out = 0;
        // SAFETY: one int in, one out, on LAMMPS's checked communicator.
        mpi_result("MPI_Allreduce", unsafe { ffi::pb_mpi_any(self.comm, flag as c_int, &mut out) })?;
        Ok(out != 0)
    }

    fn send_mpi(&self, to: usize, tag: i32, data: &[f64]) -> Result<()> {
        let n = count(data.len())?;
        // SAFETY: `data` is readable for n doubles for the call's duration (MPI_Send is blocking).
        mpi_result("MPI_Send", unsafe { ffi::pb_mpi_send(self.comm, data.as_ptr(), n, to as c_int, tag) })
    }

    fn receive_mpi(&self, from: usize, tag: i32) -> Result<Vec<f64>> {
        let mut n = 0;
        // SAFETY: the probe writes one int; the buffer then holds exactly the n doubles received.
        mpi_result("MPI_Probe", unsafe { ffi::pb_mpi_probe(self.comm, from as c_int, tag, &mut n) })?;
        let mut buf = vec![0.0; n.max(0) as usize];
        mpi_result("MPI_Recv", unsafe { ffi::pb_mpi_recv(self.comm, buf.as_mut_ptr(), n, from as c_int, tag) })?;
        Ok(buf)
    }

    fn broadcast_mpi(&self, data: &mut [u8]) -> Result<()> {
        let n = count(data.len())?;
        // SAFETY: `data` is writable for n bytes.
        mpi_result("MPI_Bcast", unsafe { ffi::pb_mpi_bcast_bytes(self.comm, data.as_mut_ptr() as *mut _, n) })
    }
}

/// A world of more than one rank only exists with the shim (see [`Lammps::world`]).
#[cfg(not(peribridge_mpi))]
impl World {
    fn any_mpi(&self, _: bool) -> Result<bool> {
        unreachable!("a world of several ranks needs the MPI shim")
    }
    fn send_mpi(&self, _: usize, _: i32, _: &[f64]) -> Result<()> {
        unreachable!("a world of several ranks needs the MPI shim")
    }
    fn receive_mpi(&self, _: usize, _: i32) -> Result<Vec<f64>> {
        unreachable!("a world of several ranks needs the MPI shim")
    }
    fn broadcast_mpi(&self, _: &mut [u8]) -> Result<()> {
        unreachable!("a world of several ranks needs the MPI shim")
    }
}

#[cfg(peribridge_mpi)]
fn count(n: usize) -> Result<c_int> {
    c_int::try_from(n).map_err(|_| LammpsError::Argument(format!("a message of {n} doubles is beyond MPI's int count")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> ShimView {
        ShimView { initialised: true, world: 0x4400_0000, rank_size: Some((1, 2)), library: "MPICH Version: 5.0.2".into() }
    }

    #[test]
    fn the_same_mpi_passes() {
        assert!(check_same_mpi(&view(), 0x4400_0000, 1, 2).is_ok());
    }

    /// An Open MPI LAMMPS (world handle 0) with an MPICH shim, in each way it can show: the
    /// shim's MPI never initialised, another world handle, another rank or size.
    #[test]
    fn another_mpi_is_named() {
        let uninit = ShimView { initialised: false, rank_size: None, ..view() };
        for (v, comm, rank, size, says) in [
            (uninit, 0, 1, 2, "not initialised"),
            (view(), 0, 1, 2, "handle 0"),
            (ShimView { rank_size: Some((0, 1)), ..view() }, 0x4400_0000, 1, 2, "rank 1 of 2"),
        ] {
            let e = check_same_mpi(&v, comm, rank, size).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains("MPICH Version: 5.0.2") && e.contains("MPICC"), "{e}");
        }
    }
}
