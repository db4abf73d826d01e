//! The owned LAMMPS handle and the one checked path every call goes through.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::ptr::NonNull;

use super::external::Anchor;
use super::{sys, LammpsError, Result, Tag};

/// One LAMMPS instance. Closed when dropped; the closures given to `fix external` live as long.
pub struct Lammps {
    ptr: NonNull<c_void>,
    /// Boxed: LAMMPS holds each anchor's address, which must not move when the Vec grows.
    #[allow(clippy::vec_box)]
    pub(super) anchors: Vec<Box<Anchor>>,
}

/// What the loaded LAMMPS library was built with.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BuildInfo {
    /// `lammps_version`: the release date as YYYYMMDD.
    pub version: i32,
    /// Built with C++ exceptions: errors come back as messages instead of `exit()`.
    pub has_exceptions: bool,
    pub has_mpi: bool,
    pub packages: Vec<String>,
    /// Where build.rs found the library (`venv`, `pkg-config`, `LAMMPS_DIR`).
    pub source: String,
}

/// LAMMPS initialises MPI single-threaded, so no two threads may be inside LAMMPS (and MPI)
/// at once, even for different instances: every call that can reach MPI holds this lock. It is
/// never held while calling back into Rust code that takes it again (the `fix external`
/// trampoline runs under the lock of the `command` that ran it and takes none).
pub(super) fn mpi_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

pub(super) fn cstring(s: &str) -> Result<CString> {
    CString::new(s).map_err(|_| LammpsError::Argument(format!("interior NUL byte in {s:?}")))
}

/// Instances open now, and whether [`finalize_mpi`] has ended MPI for this process.
static OPEN: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static FINALIZED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Ends MPI for this process (`lammps_mpi_finalize`) once no instance is open; returns whether
/// it did. `lammps_open_no_mpi` initialises MPI on the first open and nothing finalises it, and
/// MPICH then leaves its 1 MiB shared-memory segment (`/dev/shm/mpich_shm_*`) behind when the
/// process exits. MPI cannot be initialised twice: no instance can be opened after this, so
/// only the end of `main` calls it.
pub fn finalize_mpi() -> bool {
    use std::sync::atomic::Ordering;
    let _mpi = mpi_lock();
    if OPEN.load(Ordering::SeqCst) != 0 || FINALIZED.swap(true, Ordering::SeqCst) {
        return false;
    }
    // SAFETY: no instance is open (they count themselves under the same lock), and MPI is
    // finalised at most once; LAMMPS finalises only an MPI it initialised and not yet finalised.
    unsafe { sys::lammps_mpi_finalize() };
    true
}

/// Removes the names of this process's MPICH shared-memory segments once every process using
/// them has attached: `/dev/shm/mpich_shm_<pid in hex>_<n>` of a singleton (after the first
/// `lammps_open_no_mpi` has initialised MPI; the process is the segment's only user), and any
/// `/dev/shm/mpich_shm_*` it maps (a job's node segment, whose name MPICH chooses; called by
/// every rank once all are past `MPI_Init`). The mappings stay, and no name outlives a process
/// killed before [`finalize_mpi`] (SIGKILL, a second signal). MPICH's finalisation does not mind
/// the names gone (measured with MPICH 5.0.2 of the `lammps[mpi]` wheel). Another MPI, or an
/// MPICH naming its segments otherwise, has no such file and nothing is removed.
pub(super) fn unlink_mpich_segment() {
    let prefix = format!("mpich_shm_{:x}_", std::process::id());
    for entry in std::fs::read_dir("/dev/shm").into_iter().flatten().flatten() {
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    let maps = std::fs::read_to_string("/proc/self/maps").unwrap_or_default();
    for path in maps.lines().filter_map(|l| l.split_whitespace().nth(5)).filter(|p| p.starts_with("/dev/shm/mpich_shm_")) {
        let _ = std::fs::remove_file(path);
    }
}

impl Lammps {
    /// Opens LAMMPS with the command-line `args` (without the program name).
    pub fn open(args: &[&str]) -> Result<Self> {
        if FINALIZED.load(std::sync::atomic::Ordering::SeqCst) {
            return Err(LammpsError::Open("MPI is finalised in this process: no LAMMPS instance can be opened any more".into()));
        }
        let cargs = std::iter::once("peribridge").chain(args.iter().copied()).map(cstring).collect::<Result<Vec<_>>>()?;
        if super::mpi::gate(false)? {
            return Err(LammpsError::OtherRankStopped);
        }
        let mut argv: Vec<*mut c_char> = cargs.iter().map(|s| s.as_ptr() as *mut c_char).collect();
        // SAFETY: argv holds argc pointers to NUL-terminated strings that outlive the call;
        // LAMMPS copies what it keeps. A null communicator pointer is allowed.
        let raw = unsafe { sys::lammps_open_no_mpi(argv.len() as c_int, argv.as_mut_ptr(), std::ptr::null_mut()) };
        let ptr = NonNull::new(raw).ok_or_else(|| LammpsError::Open(format!("arguments {args:?}")))?;
        OPEN.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        static UNLINKED: std::sync::Once = std::sync::Once::new();
        UNLINKED.call_once(unlink_mpich_segment);
        let lmp = Lammps { ptr, anchors: Vec::new() };
        lmp.check("(open)")?;
        lmp.check_int_sizes()?;
        lmp.check_communicator()?;
        Ok(lmp)
    }

    /// Opens LAMMPS with no screen or log output.
    pub fn open_quiet() -> Result<Self> {
        Self::open(&["-screen", "none", "-log", "none", "-nocite"])
    }

    pub(super) fn raw(&self) -> *mut c_void {
        self.ptr.as_ptr()
    }

    /// Turns a pending LAMMPS error into [`LammpsError::Command`] for `command`.
    pub(super) fn check(&self, command: &str) -> Result<()> {
        // SAFETY: the handle is valid for the lifetime of self.
        if unsafe { sys::lammps_has_error(self.raw()) } == 0 {
            return Ok(());
        }
        let mut buf = vec![0u8; 4096];
        // SAFETY: buf is writable for buf.len() bytes; LAMMPS NUL-terminates within that size.
        unsafe { sys::lammps_get_last_error_message(self.raw(), buf.as_mut_ptr() as *mut c_char, buf.len() as c_int) };
        let message = CStr::from_bytes_until_nul(&buf)
            .map(|s| s.to_string_lossy().trim().to_string())
            .unwrap_or_else(|_| "(unreadable LAMMPS message)".into());
        Err(LammpsError::Command { command: command.to_string(), message })
    }

    /// LAMMPS's MPI_COMM_WORLD must be the launcher's job: an `mpirun` of another MPI than the
    /// one LAMMPS links starts N processes that each see a world of one, and would run the
    /// same thing N times over.
    fn check_communicator(&self) -> Result<()> {
        let (rank, size) = crate::parallel::launcher();
        let (world_rank, world_size) = (self.extract_setting("world_rank"), self.extract_setting("world_size"));
        if world_size as usize != size || world_rank as usize != rank {
            return Err(LammpsError::Open(format!(
                "the launcher started rank {rank} of {size}, but LAMMPS's MPI sees rank {world_rank} of {world_size}: this mpirun belongs to another MPI than the one LAMMPS links (LAMMPS from {}, {}); start peribridge with that MPI's mpirun (for the wheel's LAMMPS, .venv/bin/mpirun)",
                self.build_info().source,
                if self.build_info().has_mpi { "built with MPI" } else { "built without MPI" }
            )));
        }
        Ok(())
    }

    fn check_int_sizes(&self) -> Result<()> {
        for (setting, expected) in [("tagint", std::mem::size_of::<Tag>()), ("bigint", 8)] {
            let actual = self.extract_setting(setting);
            if actual as usize != expected {
                return Err(LammpsError::IntSize { setting, actual, expected });
            }
        }
        Ok(())
    }

    /// Executes one LAMMPS command; an error carries LAMMPS's message and the command. A string
    /// that LAMMPS would read as more than one command (a line break or any other control
    /// character, a continuation `&` at its end) is refused before LAMMPS sees it.
    pub fn command(&mut self, cmd: &str) -> Result<()> {
        if let Some(c) = cmd.chars().find(|&c| c.is_control() || c == '\u{2028}' || c == '\u{2029}') {
            return Err(LammpsError::Argument(format!("{cmd:?} is not one LAMMPS command: it holds the control character {c:?}")));
        }
        if cmd.trim_end().ends_with('&') {
            return Err(LammpsError::Argument(format!("{cmd:?} is not one LAMMPS command: it ends in the continuation '&'")));
        }
        let c = cstring(cmd)?;
        // SAFETY: valid handle and NUL-terminated command; the returned pointer is LAMMPS's own
        // and not freed by us.
        unsafe {
            let _mpi = mpi_lock();
            sys::lammps_command(self.raw(), c.as_ptr())
        };
        self.check(cmd)?;
        self.take_callback_failure(cmd)
    }

    /// Executes each item as one [`command`](Self::command), stopping at the first error.
    pub fn commands<'a>(&mut self, cmds: impl IntoIterator<Item = &'a str>) -> Result<()> {
        cmds.into_iter().try_for_each(|c| self.command(c))
    }

    /// `lammps_extract_setting`: an integer setting (`dimension`, `nlocal`, `tagint` …), -1 if
    /// unknown.
    pub fn extract_setting(&self, name: &str) -> i32 {
        let Ok(c) = cstring(name) else { return -1 };
        // SAFETY: valid handle and NUL-terminated name.
        unsafe { sys::lammps_extract_setting(self.raw(), c.as_ptr()) }
    }

    /// A global scalar of LAMMPS (`dt`, `ntimestep`, `boxlo` …) as f64, if it exists and is numeric.
    pub fn extract_global(&self, name: &str) -> Option<f64> {
        let c = cstring(name).ok()?;
        // SAFETY: valid handle and name; the pointer is used at once, before any other call,
        // and read with the data type LAMMPS reports for it.
        unsafe {
            let kind = sys::lammps_extract_global_datatype(self.raw(), c.as_ptr());
            let p = sys::lammps_extract_global(self.raw(), c.as_ptr());
            if p.is_null() {
                return None;
            }
            match kind {
                k if k == sys::_LMP_DATATYPE_CONST::LAMMPS_DOUBLE as i32 => Some(*(p as *const f64)),
                k if k == sys::_LMP_DATATYPE_CONST::LAMMPS_INT as i32 => Some(*(p as *const i32) as f64),
                k if k == sys::_LMP_DATATYPE_CONST::LAMMPS_INT64 as i32 => Some(*(p as *const i64) as f64),
                _ => None,
            }
        }
    }

    /// The value of the equal-style expression `expr` now (`count(g)`, `v_x*2` …), through a
    /// temporary variable.
    pub fn evaluate(&mut self, expr: &str) -> Result<f64> {
        const NAME: &str = "peribridge_eval";
        self.command(&format!("variable {NAME} equal {expr}"))?;
        let c = cstring(NAME)?;
        // SAFETY: valid handle and name; for an equal-style variable LAMMPS returns a pointer to
        // a double it allocated for us, which `lammps_free` releases.
        let v = unsafe {
            let _mpi = mpi_lock();
            let p = sys::lammps_extract_variable(self.raw(), c.as_ptr(), std::ptr::null());
            if p.is_null() {
                None
            } else {
                let v = *(p as *const f64);
                sys::lammps_free(p);
                Some(v)
            }
        };
        self.check(&format!("variable {NAME} equal {expr}"))?;
        self.command(&format!("variable {NAME} delete"))?;
        v.ok_or_else(|| LammpsError::Argument(format!("{expr:?} did not evaluate to a number")))
    }

    /// The global scalar of compute `id` now (LAMMPS invokes it if it is not current: a
    /// `reduce` over per-atom energies needs them tallied on this step, as at thermo steps).
    pub fn compute_scalar(&mut self, id: &str) -> Result<f64> {
        let c = cstring(id)?;
        // SAFETY: valid handle and id; for a global scalar LAMMPS returns a pointer to its own
        // double (null if there is none), read at once and not freed.
        let v = unsafe {
            let _mpi = mpi_lock();
            let p = sys::lammps_extract_compute(
                self.raw(),
                c.as_ptr(),
                sys::_LMP_STYLE_CONST::LMP_STYLE_GLOBAL as c_int,
                sys::_LMP_TYPE_CONST::LMP_TYPE_SCALAR as c_int,
            );
            (!p.is_null()).then(|| *(p as *const f64))
        };
        self.check(&format!("compute {id} (its scalar)"))?;
        v.ok_or_else(|| LammpsError::Argument(format!("compute {id} has no global scalar")))
    }

    /// The current time step number.
    pub fn timestep(&self) -> i64 {
        self.extract_global("ntimestep").map_or(0, |v| v as i64)
    }

    /// Total number of atoms.
    pub fn natoms(&self) -> usize {
        // SAFETY: valid handle.
        unsafe { sys::lammps_get_natoms(self.raw()) as usize }
    }

    /// Memory LAMMPS has allocated itself, in MiB (its own bookkeeping, the figure its
    /// "Per MPI rank memory allocation" line is made of).
    pub fn memory_mib(&self) -> f64 {
        let mut info = [0.0f64; 3];
        // SAFETY: valid handle; LAMMPS writes three doubles into info.
        unsafe { sys::lammps_memory_usage(self.raw(), info.as_mut_ptr()) };
        info[0]
    }

    /// A thermo keyword (`pe`, `ke`, `etotal` …) evaluated now.
    pub fn thermo(&mut self, keyword: &str) -> Result<f64> {
        let c = cstring(keyword)?;
        // SAFETY: valid handle and keyword.
        let v = unsafe {
            let _mpi = mpi_lock();
            sys::lammps_get_thermo(self.raw(), c.as_ptr())
        };
        self.check(&format!("thermo {keyword}"))?;
        Ok(v)
    }

    /// Creates atoms with ids, types, positions and (optionally) velocities; all must be inside
    /// the box. Returns an error naming how many were lost otherwise.
    pub fn create_atoms(&mut self, ids: &[Tag], types: &[i32], x: &[[f64; 3]], v: Option<&[[f64; 3]]>) -> Result<()> {
        let n = ids.len();
        if types.len() != n || x.len() != n || v.is_some_and(|v| v.len() != n) {
            return Err(LammpsError::Argument("create_atoms: ids, types, x (and v) differ in length".into()));
        }
        let vp = v.map_or(std::ptr::null(), |v| v.as_ptr() as *const f64);
        // SAFETY: every array holds n entries (x and v n×3 contiguous); image flags may be null.
        let created = unsafe {
            let _mpi = mpi_lock();
            sys::lammps_create_atoms(
                self.raw(),
                n as c_int,
                ids.as_ptr(),
                types.as_ptr(),
                x.as_ptr() as *const f64,
                vp,
                std::ptr::null(),
                0,
            )
        };
        self.check("create_atoms (library)")?;
        if created as usize != n {
            return Err(LammpsError::Argument(format!("create_atoms: {created} of {n} atoms created (the others are outside the box)")));
        }
        Ok(())
    }

    /// What this LAMMPS library was built with.
    pub fn build_info(&self) -> BuildInfo {
        // SAFETY: plain queries; the buffer is writable for its length and NUL-terminated by LAMMPS.
        unsafe {
            let count = sys::lammps_config_package_count();
            let mut packages = Vec::with_capacity(count.max(0) as usize);
            for i in 0..count {
                let mut buf = [0u8; 128];
                if sys::lammps_config_package_name(i, buf.as_mut_ptr() as *mut c_char, buf.len() as c_int) != 0 {
                    if let Ok(s) = CStr::from_bytes_until_nul(&buf) {
                        packages.push(s.to_string_lossy().into_owned());
                    }
                }
            }
            BuildInfo {
                version: sys::lammps_version(self.raw()),
                has_exceptions: sys::lammps_config_has_exceptions() != 0,
                has_mpi: sys::lammps_config_has_mpi_support() != 0,
                packages,
                source: env!("PERIBRIDGE_LAMMPS_SOURCE").to_string(),
            }
        }
    }

    /// Asks a running `run` to stop at the next step boundary.
    pub(super) fn force_timeout(handle: *mut c_void) {
        // SAFETY: called from the trampoline with the live handle of the running instance.
        unsafe { sys::lammps_force_timeout(handle) }
    }
}

impl Drop for Lammps {
    fn drop(&mut self) {
        // SAFETY: the handle came from lammps_open_no_mpi and is closed exactly once; the
        // callback anchors are dropped after this, when LAMMPS can no longer call them.
        let _mpi = mpi_lock();
        unsafe { sys::lammps_close(self.raw()) };
        OPEN.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
    }
}
