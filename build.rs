//! Finds LAMMPS, runs bindgen over `library.h`, and links with an rpath so that the
//! binary runs without `LD_LIBRARY_PATH`.
//!
//! Search order (DESIGN.md section 7):
//! 1. `LAMMPS_DIR` — a user's own build or install tree;
//! 2. `pkg-config liblammps` — e.g. Debian's `liblammps-dev`;
//! 3. the project's virtual environment (`PERIBRIDGE_VENV`, default `<crate>/.venv`) holding the
//!    PyPI wheel `lammps==2025.7.22.4.0` that `scripts/setup.sh` installs.
//!
//! bindgen needs libclang: `LIBCLANG_PATH` if set, else the `libclang` wheel in the same venv,
//! else a system LLVM.

use std::env;
use std::path::{Path, PathBuf};
use std::process::Command;

const SETUP_HINT: &str = "run `bash scripts/setup.sh` (installs the LAMMPS and libclang wheels into .venv), \
or point LAMMPS_DIR at a LAMMPS build that has include/lammps/library.h and liblammps.so";

/// Where the LAMMPS header and shared library were found.
struct Found {
    source: &'static str,
    include_dir: PathBuf,
    lib_dir: PathBuf,
    /// Extra directories for the rpath (the mpich wheel's `libmpi.so.12`).
    extra_rpath: Vec<PathBuf>,
    /// The `lmp` executable, for validating commands in a child process.
    lmp: Option<PathBuf>,
    defines: Vec<String>,
    /// The MPI that LAMMPS links, for peribridge's own MPI calls (`src/lammps/mpi_shim.c`).
    mpi: Option<Mpi>,
}

/// Where an MPI's header and library are.
struct Mpi {
    include: Vec<PathBuf>,
    lib_dirs: Vec<PathBuf>,
    libs: Vec<String>,
}

fn main() {
    for var in ["LAMMPS_DIR", "PKG_CONFIG_PATH", "PERIBRIDGE_VENV", "LIBCLANG_PATH"] {
        println!("cargo:rerun-if-env-changed={var}");
    }
    println!("cargo:rerun-if-changed=build.rs");

    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let venv = env::var_os("PERIBRIDGE_VENV").map(PathBuf::from).unwrap_or_else(|| manifest.join(".venv"));

    let found = from_lammps_dir().or_else(from_pkg_config).or_else(|| from_venv(&venv)).unwrap_or_else(|| {
        panic!(
            "\n\nperibridge: no LAMMPS library found (looked at LAMMPS_DIR, `pkg-config liblammps`, {}).\n  To fix: {SETUP_HINT}\n",
            venv.display()
        )
    });

    let header = found.include_dir.join("library.h");
    println!("cargo:rerun-if-changed={}", header.display());
    if env::var_os("LIBCLANG_PATH").is_none() {
        if let Some(dir) = find_libclang(&venv) {
            // bindgen loads libclang at run time (its `runtime` feature) and reads this variable.
            env::set_var("LIBCLANG_PATH", dir);
        }
    }

    let mut builder = bindgen::Builder::default()
        .header(header.to_string_lossy())
        .allowlist_function("lammps_.*")
        .allowlist_type("FixExternalFnPtr|_LMP_.*")
        .allowlist_var("LMP_.*|LAMMPS_.*")
        .rustified_enum("_LMP_.*")
        .layout_tests(false)
        .generate_comments(false);
    for d in &found.defines {
        builder = builder.clang_arg(format!("-D{d}"));
    }
    let bindings = builder.generate().unwrap_or_else(|e| {
        panic!("\n\nperibridge: bindgen could not process {}: {e}\n  libclang is needed: {SETUP_HINT}\n  (or set LIBCLANG_PATH to a directory holding libclang.so)\n", header.display())
    });
    println!("cargo::rustc-check-cfg=cfg(lammps_bigbig)");
    if found.defines.iter().any(|d| d == "LAMMPS_BIGBIG") {
        println!("cargo:rustc-cfg=lammps_bigbig");
    }
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    bindings.write_to_file(out.join("lammps_bindings.rs")).unwrap();

    println!("cargo:rustc-link-search=native={}", found.lib_dir.display());
    println!("cargo:rustc-link-lib=dylib=lammps");
    build_mpi_shim(found.mpi.as_ref());
    // DT_RPATH (not RUNPATH): it also covers the dependencies of liblammps (libmpi.so.12 of
    // the mpich wheel), which RUNPATH would not.
    let mut rpath = vec![found.lib_dir.clone()];
    rpath.extend(found.extra_rpath.iter().cloned());
    // The MPI's own library directory (mpicc's -L), which a user's LAMMPS links as well.
    rpath.extend(found.mpi.iter().flat_map(|m| m.lib_dirs.iter().cloned()).filter(|d| !found.extra_rpath.contains(d)));
    let rpath: Vec<String> = rpath.iter().map(|p| p.display().to_string()).collect();
    println!("cargo:rustc-link-arg=-Wl,--disable-new-dtags,-rpath,{}", rpath.join(":"));
    println!("cargo:rustc-env=PERIBRIDGE_LAMMPS_SOURCE={}", found.source);
    println!("cargo:rustc-env=PERIBRIDGE_LAMMPS_LIBDIR={}", found.lib_dir.display());
    let lmp = found.lmp.map(|p| p.display().to_string()).unwrap_or_default();
    println!("cargo:rustc-env=PERIBRIDGE_LAMMPS_LMP={lmp}");
    let potentials = found.lib_dir.join("share/lammps/potentials");
    let potentials = if potentials.is_dir() { potentials.display().to_string() } else { String::new() };
    println!("cargo:rustc-env=PERIBRIDGE_LAMMPS_POTENTIALS={potentials}");
}

fn has_lib(dir: &Path) -> bool {
    dir.join("liblammps.so").exists()
}

fn from_lammps_dir() -> Option<Found> {
    let root = PathBuf::from(env::var_os("LAMMPS_DIR")?);
    let include_dir = ["include/lammps", "include", "src"].iter().map(|d| root.join(d)).find(|d| d.join("library.h").exists());
    let lib_dir = ["lib", "lib64", ".", "build"].iter().map(|d| root.join(d)).find(|d| has_lib(d));
    match (include_dir, lib_dir) {
        (Some(include_dir), Some(lib_dir)) => {
            let lmp = ["bin/lmp", "lmp", "build/lmp"].iter().map(|p| root.join(p)).find(|p| p.exists());
            Some(Found { source: "LAMMPS_DIR", include_dir, lib_dir, extra_rpath: vec![], lmp, defines: bigbig_define(), mpi: mpicc() })
        }
        _ => panic!(
            "\n\nperibridge: LAMMPS_DIR={} has no library.h (looked in include/lammps, include, src) \
             or no liblammps.so (looked in lib, lib64, ., build). Build LAMMPS with \
             -D BUILD_SHARED_LIBS=on, or unset LAMMPS_DIR.\n",
            root.display()
        ),
    }
}

fn bigbig_define() -> Vec<String> {
    if env::var_os("LAMMPS_BIGBIG").is_some() {
        vec!["LAMMPS_BIGBIG".into()]
    } else {
        vec!["LAMMPS_SMALLBIG".into()]
    }
}

fn pkg_config(args: &[&str]) -> Option<String> {
    let out = Command::new("pkg-config").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn from_pkg_config() -> Option<Found> {
    let cflags = pkg_config(&["--cflags", "liblammps"])?;
    let libdir = PathBuf::from(pkg_config(&["--variable=libdir", "liblammps"])?);
    let mut include_dirs = vec![];
    let mut defines = vec![];
    for flag in cflags.split_whitespace() {
        if let Some(dir) = flag.strip_prefix("-I") {
            include_dirs.push(PathBuf::from(dir));
            include_dirs.push(PathBuf::from(dir).join("lammps"));
        } else if let Some(d) = flag.strip_prefix("-D") {
            defines.push(d.to_string());
        }
    }
    include_dirs.push(PathBuf::from("/usr/include/lammps"));
    let include_dir = include_dirs.into_iter().find(|d| d.join("library.h").exists());
    match include_dir {
        // A stale .pc (the wheel's names its build-time prefix) is skipped, not trusted.
        Some(include_dir) if has_lib(&libdir) => {
            let lmp = ["/usr/bin/lmp", "/usr/bin/lmp_serial"].iter().map(PathBuf::from).find(|p| p.exists());
            Some(Found { source: "pkg-config", include_dir, lib_dir: libdir, extra_rpath: vec![], lmp, defines, mpi: mpicc() })
        }
        _ => {
            println!("cargo:warning=pkg-config liblammps points at a missing library.h or liblammps.so; ignored");
            None
        }
    }
}

/// `<venv>/lib/python3.X/site-packages/<package>`.
fn site_package(venv: &Path, package: &str) -> Option<PathBuf> {
    let lib = venv.join("lib");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&lib)
        .ok()?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("python")))
        .map(|p| p.join("site-packages").join(package))
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    dirs.pop()
}

fn from_venv(venv: &Path) -> Option<Found> {
    let pkg = site_package(venv, "lammps")?;
    let include_dir = pkg.join("include/lammps");
    if !include_dir.join("library.h").exists() || !has_lib(&pkg) {
        return None;
    }
    // The wrapper script sets the library path the bare executable needs for libmpi.
    let lmp = Some(venv.join("bin/lmp")).filter(|p| p.exists());
    Some(Found {
        source: "venv",
        include_dir,
        lib_dir: pkg,
        extra_rpath: vec![venv.join("lib")],
        lmp,
        defines: vec!["LAMMPS_SMALLBIG".into()],
        // The mpich wheel LAMMPS's wheel depends on: its mpi.h and libmpi.so.12.
        mpi: Some(Mpi { include: vec![venv.join("include")], lib_dirs: vec![venv.join("lib")], libs: vec!["mpi".into()] })
            .filter(|m| m.include[0].join("mpi.h").exists()),
    })
}

/// The MPI of `mpicc` (`MPICC` if set), from `mpicc -show`: for a LAMMPS built by the user,
/// whose MPI is the one its build found. None without one (LAMMPS then runs serially only).
fn mpicc() -> Option<Mpi> {
    println!("cargo:rerun-if-env-changed=MPICC");
    let cc = env::var("MPICC").unwrap_or_else(|_| "mpicc".into());
    let out = Command::new(&cc).arg("-show").output().ok().filter(|o| o.status.success())?;
    let mut mpi = Mpi { include: vec![], lib_dirs: vec![], libs: vec![] };
    for flag in String::from_utf8_lossy(&out.stdout).split_whitespace() {
        if let Some(d) = flag.strip_prefix("-I") {
            mpi.include.push(d.into());
        } else if let Some(d) = flag.strip_prefix("-L") {
            mpi.lib_dirs.push(d.into());
        } else if let Some(l) = flag.strip_prefix("-l") {
            mpi.libs.push(l.into());
        }
    }
    (!mpi.libs.is_empty()).then_some(mpi)
}

/// Compiles the MPI shim against `mpi` and links its library; cfg `peribridge_mpi` tells the
/// crate it is there. Without an MPI, the crate's MPI world is a single rank.
fn build_mpi_shim(mpi: Option<&Mpi>) {
    println!("cargo::rustc-check-cfg=cfg(peribridge_mpi)");
    println!("cargo:rerun-if-changed=src/lammps/mpi_shim.c");
    let Some(mpi) = mpi else { return };
    let mut build = cc::Build::new();
    build.file("src/lammps/mpi_shim.c").warnings(true);
    for d in &mpi.include {
        build.include(d);
    }
    build.compile("peribridge_mpi_shim");
    for d in &mpi.lib_dirs {
        println!("cargo:rustc-link-search=native={}", d.display());
    }
    for l in &mpi.libs {
        println!("cargo:rustc-link-lib=dylib={l}");
    }
    println!("cargo:rustc-cfg=peribridge_mpi");
}

fn find_libclang(venv: &Path) -> Option<PathBuf> {
    if let Some(dir) = site_package(venv, "clang").map(|p| p.join("native")) {
        if dir.join("libclang.so").exists() {
            return Some(dir);
        }
    }
    let mut llvm: Vec<PathBuf> = std::fs::read_dir("/usr/lib")
        .ok()?
        .filter_map(|e| e.ok())
        .map(|e| e.path().join("lib"))
        .filter(|p| p.to_string_lossy().contains("llvm-"))
        .filter(|p| {
            std::fs::read_dir(p).is_ok_and(|mut d| d.any(|f| f.is_ok_and(|f| f.file_name().to_string_lossy().starts_with("libclang"))))
        })
        .collect();
    llvm.sort();
    llvm.pop()
}
