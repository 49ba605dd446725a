#!/usr/bin/env bash
# grainflow against LIGGGHTS on cohesive head-on impacts: two spheres (r = 1 mm, ρ = 2500,
# E = 1e7 Pa, ν = 0.3, e = 0.5, frictionless) meet in free space at relative speeds from
# 2 mm/s to 0.3 m/s, then one such sphere hits a plane wall (LIGGGHTS `fix wall/gran`), with
# the simplified JKR cohesion (LIGGGHTS `cohesion sjkr`, cohesionEnergyDensity k; grainflow
# `cohesion_energy_density`) and without it; both codes run 5000 steps of 1 µs from the
# same state. Per speed: the relative velocity after the contact over the one before (the
# effective restitution; about 0 when the pair stuck), the final gap (distance of the
# centres less 2r, or of the centre to the wall less r) per code, and the digits to which
# the two gaps agree.
#
# Usage: bench/compare_liggghts_cohesion.sh [k]   (default 1e5 J/m³; a few seconds)
# Needs: apt-get install liggghts (binary liggghts), python3.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$here/.."
k="${1:-1e5}"
command -v liggghts >/dev/null || { echo "error: no liggghts binary; run apt-get install liggghts" >&2; exit 1; }
(cd "$root" && cargo build --release --quiet)
work="$(mktemp -d /tmp/grainflow-cohesion.XXXXXX)"
echo "work directory: $work" >&2
printf '%-5s %-8s %-6s %16s %16s %17s %17s %7s\n' "case" "v (m/s)" "k" "e_eff grainflow" "e_eff LIGGGHTS" "gap grainflow" "gap LIGGGHTS" "digits"
for kk in "$k" 0; do
  for v in 0.002 0.005 0.01 0.02 0.05 0.1 0.3; do
    vh=$(python3 -c "print($v / 2)")
    lig=$(cd "$work" && liggghts -var k "$kk" -var vh "$vh" -in "$here/liggghts/cohesion_impact.in" \
      -log none | sed -n 's/^RESULT //p')
    cat > "$work/scene.toml" <<TOML
[domain]
min = [-0.005, -0.005, -0.005]
max = [0.005, 0.005, 0.005]
gravity = [0.0, 0.0, 0.0]

[materials.m]
density = 2500.0
young = 1e7
poisson = 0.3
restitution = 0.5
friction = 0.0
cohesion_energy_density = $kk

[contact]
normal = "hertz"

[[particles]]
type = "lattice"
radius = 0.001
min = [-0.0020005, -0.001, -0.001]
count = [1, 1, 1]
velocity = [$vh, 0.0, 0.0]

[[particles]]
type = "lattice"
radius = 0.001
min = [0.0000005, -0.001, -0.001]
count = [1, 1, 1]
velocity = [-$vh, 0.0, 0.0]

[time]
dt = 1e-6
steps = 5000

[output]
vtk_every = 0
TOML
    "$root/target/release/grainflow" run "$work/scene.toml" --quiet --threads 1 --out "$work/gf" >/dev/null
    python3 - "$v" "$kk" "$lig" "$work/gf/final_state.csv" <<'PY'
import csv, sys
v, k, lig, path = float(sys.argv[1]), sys.argv[2], sys.argv[3].split(), sys.argv[4]
rows = sorted(csv.DictReader(open(path)), key=lambda r: int(r["id"]))
dx = float(rows[1]["x"]) - float(rows[0]["x"])
dv = float(rows[1]["vx"]) - float(rows[0]["vx"])
ldx, ldv = float(lig[1]), float(lig[3])
import math
# Agreement of the final separation (gap = distance − 2r, which the contact forces set),
# in significant digits.
gap, lgap = dx - 0.002, ldx - 0.002
digits = float("inf") if gap == lgap else -math.log10(abs(gap - lgap) / abs(lgap))
print(f"pair  {v:<8g} {k:<6} {dv / v:16.9f} {ldv / v:16.9f} {gap:17.9e} {lgap:17.9e} {digits:7.1f}")
PY
  done
done

for kk in "$k" 0; do
  for v in 0.002 0.01 0.1 0.3; do
    lig=$(cd "$work" && liggghts -var k "$kk" -var v "$v" -in "$here/liggghts/cohesion_wall.in" \
      -log none | sed -n 's/^RESULT //p')
    cat > "$work/wall.toml" <<TOML
[domain]
min = [-0.005, -0.005, -0.001]
max = [0.005, 0.005, 0.009]
gravity = [0.0, 0.0, 0.0]

[materials.m]
density = 2500.0
young = 1e7
poisson = 0.3
restitution = 0.5
friction = 0.0
cohesion_energy_density = $kk

[contact]
normal = "hertz"

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]

[[particles]]
type = "lattice"
radius = 0.001
min = [-0.001, -0.001, 0.0000005]
count = [1, 1, 1]
velocity = [0.0, 0.0, -$v]

[time]
dt = 1e-6
steps = 5000

[output]
vtk_every = 0
TOML
    "$root/target/release/grainflow" run "$work/wall.toml" --quiet --threads 1 --out "$work/gfw" >/dev/null
    python3 - "$v" "$kk" "$lig" "$work/gfw/final_state.csv" <<'PY'
import csv, math, sys
v, k, lig, path = float(sys.argv[1]), sys.argv[2], sys.argv[3].split(), sys.argv[4]
row = next(csv.DictReader(open(path)))
gap, lgap = float(row["z"]) - 0.001, float(lig[1]) - 0.001
e, le = float(row["vz"]) / v, float(lig[3]) / v
digits = float("inf") if gap == lgap else -math.log10(abs(gap - lgap) / abs(lgap))
print(f"wall  {v:<8g} {k:<6} {e:16.9f} {le:16.9f} {gap:17.9e} {lgap:17.9e} {digits:7.1f}")
PY
  done
done
