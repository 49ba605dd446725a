#!/usr/bin/env bash
# grainflow against LAMMPS on the rotating drum (examples/rotating_drum.toml run to 3 s),
# one after the other, each on one thread, from the same initial state: the free surface's
# dynamic angle of repose and the bed's centre of mass, averaged over the frames from 2.5 s
# (the angle is negative: the surface rises towards −x, the side the drum carries the bed up).
#
# Usage: bench/compare_lammps_drum.sh [end_s [tmin_s]]   (default 3.0 2.5; about 2 minutes)
# Needs: apt-get install lammps (binary lmp), python3.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$here/.."
end="${1:-3.0}"; tmin="${2:-2.5}"
lmp_bin="$(command -v lmp || command -v lmp_serial || true)"
if [ -z "$lmp_bin" ]; then
  echo "error: no LAMMPS binary (lmp); run apt-get install lammps" >&2
  exit 1
fi

(cd "$root" && cargo build --release --quiet)
work="$(mktemp -d /tmp/grainflow-drum.XXXXXX)"
echo "work directory: $work" >&2
start=$(date +%s.%N)
"$root/target/release/grainflow" run "$root/examples/rotating_drum.toml" --quiet --threads 1 \
  --out "$work/grainflow" --set "time.end=$end"
gf_wall=$(python3 -c "import time; print(round(time.time() - $start, 1))")
# grainflow's step and step count, as `check` prints them ("time step  DT s (...), N steps").
plan=$("$root/target/release/grainflow" check "$root/examples/rotating_drum.toml" --set "time.end=$end" \
  | grep '^time step')
dt=$(echo "$plan" | sed -n 's/^time step  *\([0-9.e+-]*\) s.*/\1/p')
steps=$(echo "$plan" | sed -n 's/.*, \([0-9]*\) steps.*/\1/p')
python3 "$here/lammps/drum_angle.py" init "$work/grainflow/frames" "$work/init.data"
start=$(date +%s.%N)
(cd "$work" && OMP_NUM_THREADS=1 "$lmp_bin" -in "$here/lammps/drum.in" -var nsteps "$steps" \
  -var dt "$dt" -log log.lammps > lammps.out)
lmp_wall=$(python3 -c "import time; print(round(time.time() - $start, 1))")
echo "grainflow ${gf_wall} s, LAMMPS ${lmp_wall} s for $steps steps of $dt s"
python3 "$here/lammps/drum_angle.py" compare "$work/grainflow/frames" "$work/dump.drum" "$tmin" "$dt"
