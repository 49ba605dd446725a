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

# The sections both cases share: the material with cohesion $1, the law, the steps.
shared() {
  cat <<TOML
gravity = [0.0, 0.0, 0.0]

[materials.m]
density = 2500.0
young = 1e7
poisson = 0.3
restitution = 0.5
friction = 0.0
cohesion_energy_density = $1

[contact]
normal = "hertz"

[time]
dt = 1e-6
steps = 5000

[output]
vtk_every = 0

TOML
}

# One sphere of radius 1 mm with its lower corner at $1 moving at $2.
sphere() {
  printf '[[particles]]\ntype = "lattice"\nradius = 0.001\nmin = %s\ncount = [1, 1, 1]\nvelocity = %s\n\n' "$1" "$2"
}

# Runs grainflow on $work/$1.toml and prints case ($1), speed ($2), k ($3) and the
# effective restitution and final gap of both codes, from LIGGGHTS' "z vz" or "dx dv" ($4).
compare() {
  "$root/target/release/grainflow" run "$work/$1.toml" --quiet --threads 1 --out "$work/$1" >/dev/null
  python3 - "$1" "$2" "$3" "$4" "$work/$1/final_state.csv" <<'PY'
import csv, math, sys
case, v, k, lig, path = sys.argv[1], float(sys.argv[2]), sys.argv[3], sys.argv[4].split(), sys.argv[5]
rows = sorted(csv.DictReader(open(path)), key=lambda r: int(r["id"]))
if case == "pair":
    gap = float(rows[1]["x"]) - float(rows[0]["x"]) - 0.002
    e = (float(rows[1]["vx"]) - float(rows[0]["vx"])) / v
    lgap = float(lig[1]) - 0.002
else:
    gap = float(rows[0]["z"]) - 0.001
    e = float(rows[0]["vz"]) / v
    lgap = float(lig[1]) - 0.001
le = float(lig[3]) / v
digits = float("inf") if gap == lgap else -math.log10(abs(gap - lgap) / abs(lgap))
print(f"{case:<5} {v:<8g} {k:<6} {e:16.9f} {le:16.9f} {gap:17.9e} {lgap:17.9e} {digits:7.1f}")
PY
}

printf '%-5s %-8s %-6s %16s %16s %17s %17s %7s\n' "case" "v (m/s)" "k" "e_eff grainflow" "e_eff LIGGGHTS" "gap grainflow" "gap LIGGGHTS" "digits"
for kk in "$k" 0; do
  for v in 0.002 0.005 0.01 0.02 0.05 0.1 0.3; do
    vh=$(python3 -c "print($v / 2)")
    lig=$(cd "$work" && liggghts -var k "$kk" -var vh "$vh" -in "$here/liggghts/cohesion_impact.in" \
      -log none | sed -n 's/^RESULT //p')
    { printf '[domain]\nmin = [-0.005, -0.005, -0.005]\nmax = [0.005, 0.005, 0.005]\n'
      shared "$kk"
      sphere "[-0.0020005, -0.001, -0.001]" "[$vh, 0.0, 0.0]"
      sphere "[0.0000005, -0.001, -0.001]" "[-$vh, 0.0, 0.0]"; } > "$work/pair.toml"
    compare pair "$v" "$kk" "$lig"
  done
done
for kk in "$k" 0; do
  for v in 0.002 0.01 0.1 0.3; do
    lig=$(cd "$work" && liggghts -var k "$kk" -var v "$v" -in "$here/liggghts/cohesion_wall.in" \
      -log none | sed -n 's/^RESULT //p')
    { printf '[domain]\nmin = [-0.005, -0.005, -0.001]\nmax = [0.005, 0.005, 0.009]\n'
      shared "$kk"
      printf '[[walls]]\ntype = "plane"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\n'
      sphere "[-0.001, -0.001, 0.0000005]" "[0.0, 0.0, -$v]"; } > "$work/wall.toml"
    compare wall "$v" "$kk" "$lig"
  done
done
