#!/usr/bin/env bash
# Load-balancing gain on a pour, the figure of the load-balancing issue: a loose cloud
# falling into a box on 2 local workers of one thread each, static placement against
# `--balance runs`, alternated `repeats` times; prints each pair's time ratio and checks
# that both runs end in the same state.
#
# Usage: bench/lb_pour.sh [count [repeats]]   (default 60000 1)
# With 60 000 spheres each pair takes about 10 minutes on a 2-core machine. The sphere
# size and time step follow the count, so that the cloud (the box's 40 × 40 × 50 mm above
# the floor at 10 mm) keeps its solid fraction: r = 0.35–0.42 mm for 60 000 spheres.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$here/.."
count="${1:-60000}"; repeats="${2:-1}"
read -r rmin rmax dt steps every < <(python3 - "$count" <<'PY'
import sys
n = int(sys.argv[1])
s = (60000 / n) ** (1 / 3)          # radius scale against the 60 000-sphere cloud
dt = 1.75e-6 * s                    # the Hertz step scales with the radius
steps = int(round(0.07525 / dt))    # 75 ms: the cloud lands and settles
print(f"{0.00035 * s:.3g} {0.00042 * s:.3g} {dt:.3g} {steps} {max(steps // 20, 1)}")
PY
)
(cd "$root" && cargo build --release --quiet)
sets=(--set "particles.0.count=$count" --set "particles.0.radius.min=$rmin"
      --set "particles.0.radius.max=$rmax" --set "time.dt=$dt" --set "time.steps=$steps"
      --set "particles.0.velocity=[0.0,0.0,-0.5]" --set "particles.0.min=[0.0,0.0,0.01]"
      --set "particles.0.max=[0.04,0.04,0.06]"
      # The blocks the documented figures were measured on: "auto" by threads alone, as
      # before small scenes got fewer blocks (run.min_particles_per_block).
      --set "run.min_particles_per_block=1")
echo "pour of $count spheres (r $rmin–$rmax m), $steps steps of $dt s, 2 workers × 1 thread"
for _ in $(seq "$repeats"); do
  declare -A wall final
  for mode in none runs; do
    text="$("$root/target/release/grainflow" run "$root/examples/pour.toml" --quiet --no-output \
      --workers 2 --threads 1 --balance "$mode" --balance-every "$every" "${sets[@]}")"
    wall[$mode]="$(sed -n 's/^wall \([0-9.]*\) s.*/\1/p' <<<"$text")"
    final[$mode]="$(grep '^final:' <<<"$text")"
    echo "  --balance $mode: wall ${wall[$mode]} s; $(grep '^measured imbalance' <<<"$text")"
  done
  [[ "${final[none]}" == "${final[runs]}" ]] || { echo "final states differ" >&2; exit 1; }
  python3 -c "print(f'  balanced / static time: {${wall[runs]} / ${wall[none]}:.3f} (target <= 0.75)')"
done
