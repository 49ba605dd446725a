#!/usr/bin/env bash
# grainflow against LAMMPS on the block-settle scene, run back to back in one go, each
# single-threaded: speed ratio and the cross-check of kinetic energy and centre-of-mass
# height at the last step.
#
# Usage: bench/compare_lammps.sh [nx ny nz steps [repeats]]   (default 20 20 80 2000 3)
# The two codes alternate `repeats` times; the median of the per-pair speed ratios is
# reported (these machines are shared: single timings vary by ±15 %).
# Needs: apt-get install lammps (binary lmp), python3.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$here/.."
nx="${1:-20}"; ny="${2:-20}"; nz="${3:-80}"; steps="${4:-2000}"; repeats="${5:-3}"
lx=$(python3 -c "print($nx*1e-3)"); ly=$(python3 -c "print($ny*1e-3)"); lz=$(python3 -c "print($nz*1e-3+10e-3)")

(cd "$root" && cargo build --release --quiet)
out="$(mktemp -d /tmp/grainflow-compare.XXXXXX)"
sets=(--set "particles.0.count=[$nx,$ny,$nz]" --set "domain.max=[$lx,$ly,$lz]"
      --set "walls.0.max=[$lx,$ly,$lz]" --set "time.steps=$steps" --set "run.blocks=[1,1,1]"
      --set "output.vtk_every=0" --set "output.stats_every=$steps")

lammps_lines=(); gf_texts=()
for _ in $(seq "$repeats"); do
  lammps_lines+=("$(OMP_NUM_THREADS=1 "$here/lammps/run_block_settle.sh" "$nx" "$ny" "$nz" "$steps" 2>/dev/null | grep '^lammps:')")
  gf_texts+=("$("$root/target/release/grainflow" run "$root/examples/block_settle.toml" --quiet --threads 1 --out "$out" "${sets[@]}")")
done

python3 - "$out" "$repeats" "${lammps_lines[@]}" "${gf_texts[@]}" <<'PY'
import sys, csv, statistics
out, n = sys.argv[1], int(sys.argv[2])
lines, texts = sys.argv[3:3 + n], sys.argv[3 + n:3 + 2 * n]
lammps_runs = [dict(kv.split("=") for kv in l.split()[1:]) for l in lines]
rates = [float(t.split("particle-steps/s")[0].split(",")[-1].split()[-1]) for t in texts]
ratios = [r / float(l["particle_steps_per_s"]) for r, l in zip(rates, lammps_runs)]
lammps = lammps_runs[-1]
rate = statistics.median(rates)
rows = list(csv.DictReader(open(f"{out}/stats.csv")))
ke = float(rows[-1]["ke_translational"])
zs = [float(r["z"]) for r in csv.DictReader(open(f"{out}/final_state.csv"))]
com = sum(zs) / len(zs)
lr = statistics.median(float(l["particle_steps_per_s"]) for l in lammps_runs)
def digits(a, b):
    import math
    return float("inf") if a == b else -math.log10(abs(a - b) / abs(b))
print(f"lammps    {lr:.3e} particle-steps/s (median)  ke_trans {float(lammps['ke_trans']):.12e}  com_z {float(lammps['com_z']):.12e}")
print(f"grainflow {rate:.3e} particle-steps/s (median)  ke_trans {ke:.12e}  com_z {com:.12e}")
print("speed ratios grainflow/lammps per pair of runs: " + ", ".join(f"{r:.3f}" for r in ratios))
print(f"median speed ratio grainflow/lammps: {statistics.median(ratios):.3f}")
print(f"agreement: ke_trans {digits(ke, float(lammps['ke_trans'])):.1f} digits, com_z {digits(com, float(lammps['com_z'])):.1f} digits")
PY
