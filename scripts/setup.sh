#!/usr/bin/env bash
# Installs what peribridge needs, without root where it can:
#   - LAMMPS 2025.7.22.4.0 (PyPI wheel, with the MPICH wheel of its `mpi` extra) and
#   - libclang 18.1.1 (PyPI wheel, for bindgen)
# into a project-local virtual environment (.venv, or $PERIBRIDGE_VENV).
# Idempotent: a second run only checks.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${PERIBRIDGE_VENV:-$PWD/.venv}"
LAMMPS_WHEEL="lammps[mpi]==2025.7.22.4.0"
LIBCLANG_WHEEL="libclang==18.1.1"

say() { printf 'setup: %s\n' "$*" >&2; }

if ! command -v cargo >/dev/null 2>&1; then
  say "no Rust toolchain (cargo) found: install it with rustup (https://rustup.rs), then run this again"
  exit 1
fi

python=""
for p in python3 python; do
  if command -v "$p" >/dev/null 2>&1 && "$p" -c 'import sys; sys.exit(sys.version_info < (3, 9))'; then python="$p"; break; fi
done
if [ -z "$python" ] || ! "$python" -c 'import venv, ensurepip' >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing python3-venv (Debian)"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3 python3-venv >/dev/null
    python=python3
  else
    say "python3 with the venv module is needed: apt-get install python3-venv (as root)"
    exit 1
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  say "creating $VENV"
  "$python" -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import importlib.metadata as m, sys; sys.exit(m.version("lammps") != "2025.7.22.4.0" or m.version("libclang") != "18.1.1")' 2>/dev/null; then
  say "installing $LAMMPS_WHEEL and $LIBCLANG_WHEEL into $VENV"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check "$LAMMPS_WHEEL" "$LIBCLANG_WHEEL"
fi
say "LAMMPS $("$VENV/bin/python" -c 'import importlib.metadata as m; print(m.version("lammps"))') and libclang ready in $VENV"
