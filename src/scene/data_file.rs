//! The structure a scene names (`lattice.read_data`), read as a stream before LAMMPS opens it:
//! a regular file (a FIFO or a device is refused before it is opened, and it is opened without
//! blocking), text throughout, of a size a structure of the scene can have, whose header
//! declares what LAMMPS will allocate for: the scene's atoms and types, and nothing else.
//! LAMMPS allocates for a header's counts before it reads a line of the sections, so a header
//! of 10⁹ atoms is refused here, not found short after 23 GB.

use std::io::Read;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// The largest structure file read: 1 GiB, 2·10⁷ sites (the most a scene takes) at ~50 bytes a
/// line. A scene's own bound is [`bytes_for`] its sites.
pub const MAX_STRUCTURE_BYTES: u64 = 1 << 30;

/// The size a structure of `sites` atoms may have: 1 MiB of header and comments and 512 bytes
/// an atom, five times an `Atoms` line of three 24-digit coordinates with image flags and room
/// for a `Velocities` section.
pub fn bytes_for(sites: usize) -> u64 {
    (1 << 20) + 512 * sites as u64
}

/// What the header (the lines after the first, up to the first section) declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub atoms: u64,
    pub atom_types: u64,
}

/// A structure file read through once.
#[derive(Debug, Clone)]
pub struct Scan {
    /// FNV-1a of its bytes ([`super::digest`]).
    pub digest: String,
    pub bytes: u64,
    pub header: Header,
    /// Whether it holds a `Velocities` section.
    pub velocities: bool,
}

/// Reads `path` in chunks, never holding more than its first 64 KiB; `Err` says what is wrong,
/// as a phrase ("not a regular file", "not text: a NUL byte at byte 4100").
pub fn scan(path: &str) -> Result<Scan, String> {
    const HEAD: usize = 64 << 10;
    let path = Path::new(path);
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => "not found".to_string(),
        _ => format!("unreadable ({e})"),
    })?;
    if !meta.is_file() {
        return Err("not a regular file".into());
    }
    let too_large = || format!("larger than {MAX_STRUCTURE_BYTES} bytes");
    if meta.len() > MAX_STRUCTURE_BYTES {
        return Err(too_large());
    }
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
        .open(path)
        .map_err(|e| e.to_string())?;
    if !file.metadata().map_err(|e| e.to_string())?.is_file() {
        return Err("not a regular file".into());
    }
    let (mut hash, mut total, mut head) = (0xcbf2_9ce4_8422_2325u64, 0u64, Vec::new());
    let mut velocities = false;
    // The last bytes of the previous chunk, so that a "\nVelocities" across two is seen.
    let mut tail: Vec<u8> = b"\n".to_vec();
    let mut chunk = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut chunk).map_err(|e| e.to_string())?;
        if n == 0 {
            break;
        }
        let c = &chunk[..n];
        if let Some(k) = c.iter().position(|&b| b == 0) {
            return Err(format!("not text: a NUL byte at byte {}", total + k as u64));
        }
        hash = c.iter().fold(hash, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3));
        let joined: Vec<u8> = tail.iter().chain(c).copied().collect();
        velocities |= joined.windows(11).any(|w| w == b"\nVelocities");
        tail = joined[joined.len().saturating_sub(10)..].to_vec();
        if head.len() < HEAD {
            head.extend_from_slice(&c[..c.len().min(HEAD - head.len())]);
        }
        total += n as u64;
        if total > MAX_STRUCTURE_BYTES {
            return Err(too_large());
        }
    }
    let header = header(&String::from_utf8_lossy(&head))?;
    Ok(Scan { digest: format!("{hash:016x}"), bytes: total, header, velocities })
}

/// The header's counts: `N atoms` and `N atom types` are read, box lines pass, and any other
/// count (bonds, angles, extra per-atom slots, ellipsoids …) must be 0 for `atom_style atomic`.
fn header(text: &str) -> Result<Header, String> {
    let (mut atoms, mut atom_types) = (None, None);
    for line in text.lines().skip(1) {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        if ["xlo xhi", "ylo yhi", "zlo zhi", "xy xz yz"].iter().any(|b| line.ends_with(b)) {
            continue;
        }
        let mut words = line.split_whitespace();
        let first = words.next().unwrap_or("");
        let keyword = words.collect::<Vec<_>>().join(" ");
        let Ok(n) = first.parse::<u64>() else {
            if first.parse::<f64>().is_ok() || first.starts_with('-') {
                return Err(format!("a header line {line:?} with a count LAMMPS does not read"));
            }
            // The first section (Atoms, Masses, Velocities …) ends the header.
            break;
        };
        match keyword.as_str() {
            "atoms" => atoms = Some(n),
            "atom types" => atom_types = Some(n),
            _ if n == 0 => {}
            _ => return Err(format!("a header that declares {n} {keyword}: a structure of atoms alone (atom_style atomic) has none")),
        }
    }
    match (atoms, atom_types) {
        (Some(atoms), Some(atom_types)) => Ok(Header { atoms, atom_types }),
        (None, _) => Err("no LAMMPS data file header (no \"N atoms\" line)".into()),
        (_, None) => Err("no \"N atom types\" line in its header".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scanned(text: &[u8]) -> Result<Scan, String> {
        let tmp = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(tmp.path(), text).unwrap();
        scan(tmp.path().to_str().unwrap())
    }

    #[test]
    fn a_header_declares_atoms_and_types_and_nothing_else() {
        let good = b"title\n\n3 atoms\n1 atom types\n0 bonds\n0 1 xlo xhi\n\nAtoms # atomic\n\n1 1 0 0 0\n";
        let s = scanned(good).unwrap();
        assert_eq!(s.header, Header { atoms: 3, atom_types: 1 });
        assert_eq!(s.digest, super::super::digest(good));
        assert!(!s.velocities);
        assert!(scanned(b"t\n\n3 atoms\n1 atom types\n\nAtoms\n\n1 1 0 0 0\n\nVelocities\n\n1 0 0 0\n").unwrap().velocities);
        for (text, says) in [
            (&b"t\n\n3 atoms\n1 atom types\n2 bonds\n\nAtoms\n"[..], "declares 2 bonds"),
            (b"t\n\n3 atoms\n\nAtoms\n", "atom types"),
            (b"this is not a data file\n", "no LAMMPS data file header"),
            (b"t\n\n-3 atoms\n1 atom types\n", "count LAMMPS does not read"),
            (b"t\n\n3 atoms\n1 atom types\n\nAtoms\n\n1 1 0 0 0\x00\n", "NUL byte at byte 41"),
        ] {
            let e = scanned(text).unwrap_err();
            assert!(e.contains(says), "{e}");
        }
    }
}
