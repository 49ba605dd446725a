#!/usr/bin/env bash
# Run the LAMMPS side of the grainflow block-settle benchmark / cross-check.
#
# Usage: bench/lammps/run_block_settle.sh [nx ny nz steps] [extra lmp args...]
#   defaults: 20 20 80 2000
#   e.g.      bench/lammps/run_block_settle.sh 40 40 80 2000
#             bench/lammps/run_block_settle.sh 20 20 80 2000 -var dumpend 1
# Env: LAMMPS_BIN  (override binary), LAMMPS_OUT (work dir for log/dumps;
#      default: a fresh mktemp dir, printed on stderr),
#      LAMMPS_ATOMS=data|lattice (default data if python3 exists: positions from
#      make_block_data.py as exact decimals; lattice: LAMMPS create_atoms, <=1 ulp off).
# Runs single-threaded, single process (no mpirun), and prints one summary line:
#   lammps: particles=N steps=S loop_seconds=T particle_steps_per_s=P ke_trans=.. ke_rot=.. com_z=..
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
input="$here/block_settle.in"

nx="${1:-20}"; ny="${2:-20}"; nz="${3:-80}"; steps="${4:-2000}"
[ $# -ge 4 ] && shift 4 || shift $#

lmp_bin="${LAMMPS_BIN:-}"
if [ -z "$lmp_bin" ]; then
  for cand in lmp lmp_serial lmp_mpi; do
    if command -v "$cand" >/dev/null 2>&1; then lmp_bin="$(command -v "$cand")"; break; fi
  done
fi
if [ -z "$lmp_bin" ] || ! command -v "$lmp_bin" >/dev/null 2>&1; then
  echo "error: no LAMMPS binary found (tried lmp, lmp_serial, lmp_mpi); run apt-get install lammps" >&2
  exit 1
fi
lmp_help="$("$lmp_bin" -h 2>/dev/null || true)"
if ! grep -q 'GRANULAR' <<<"$lmp_help"; then
  echo "error: $lmp_bin lacks the GRANULAR package (needed for gran/hooke/history, wall/gran)" >&2
  exit 1
fi

out="${LAMMPS_OUT:-$(mktemp -d /tmp/grainflow-lammps.XXXXXX)}"
mkdir -p "$out"
log="$out/log.lammps"
echo "# lammps binary: $lmp_bin; log: $log" >&2

atoms_mode="${LAMMPS_ATOMS:-}"
if [ -z "$atoms_mode" ]; then
  if command -v python3 >/dev/null 2>&1; then atoms_mode=data; else atoms_mode=lattice; fi
fi
data_args=()
if [ "$atoms_mode" = data ]; then
  python3 "$here/make_block_data.py" "$nx" "$ny" "$nz" "$out/block.data"
  data_args=(-var usedata 1 -var data "$out/block.data")
fi
echo "# atoms from: $atoms_mode" >&2

export OMP_NUM_THREADS=1
( cd "$out" && "$lmp_bin" -in "$input" -log "$log" -screen none -nocite \
    -var nx "$nx" -var ny "$ny" -var nz "$nz" -var steps "$steps" "${data_args[@]}" "$@" ) || {
  echo "error: lmp failed (exit $?); tail of $log:" >&2; tail -n 20 "$log" >&2; exit 1; }

# "Loop time of 1.234 on 1 procs for 2000 steps with 32000 atoms"
loopline="$(grep -E '^Loop time of' "$log" | tail -n 1)"
final="$(grep -E '^grainflow-xcheck-final: step=' "$log" | tail -n 1)"
if [ -z "$loopline" ] || [ -z "$final" ]; then
  echo "error: could not parse loop time / final line from $log" >&2; exit 1
fi
t="$(awk '{print $4}' <<<"$loopline")"
s="$(awk '{print $9}' <<<"$loopline")"
n="$(awk '{print $12}' <<<"$loopline")"
field() { sed -nE "s/.*[ :]$1=([^ ]+).*/\1/p" <<<"$final"; }
pps="$(awk -v n="$n" -v s="$s" -v t="$t" 'BEGIN{printf "%.6g", n*s/t}')"
echo "lammps: particles=$n steps=$s loop_seconds=$t particle_steps_per_s=$pps ke_trans=$(field ke_trans) ke_rot=$(field ke_rot) com_z=$(field com_z) contacts_pp=$(field contacts_pp)"
