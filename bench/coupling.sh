#!/usr/bin/env bash
# The cost of a rigid body: the 3D dam break (40,000 particles, 0.3 s) without a solid, with a
# 0.6 m box as a static obstacle, and with the same box as a rigid body (0.5 ρ0) the surge
# carries, run in turns ROUNDS times, with the weakly compressible solver or (SOLVER = dfsph)
# DFSPH. Prints each run's particle-steps per second and phases.
#
#   bench/coupling.sh [ROUNDS] [SOLVER]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
solver=${2:-muller2003}
cargo build --release -p eddy-cli >&2
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
box='min = [1.1, 0.0, 0.2]\nmax = [1.7, 0.6, 0.8]'
for v in none obstacle body; do
  sed -e 's/^duration = .*/duration = 0.3/' -e 's/^every = .*/every = 1.0/' \
      -e 's/^formats = .*/formats = ["vtk"]\nvideo = false/' scenes/dam-break-3d.toml > "$dir/$v.toml"
  printf '\n[solver]\nmethod = "%s"\n' "$solver" >> "$dir/$v.toml"
done
printf "\n[[obstacle]]\n$box\n" >> "$dir/obstacle.toml"
printf "\n[[body]]\n$box\ndensity = 500.0\n" >> "$dir/body.toml"
for _ in $(seq "$rounds"); do
  for v in none obstacle body; do
    target/release/eddy run "$dir/$v.toml" --out "$dir/out-$v" --json --quiet | python3 -c "
import json, sys
s = json.load(sys.stdin)
p = ', '.join(f'{k} {v:.2f} s' for k, v in s['phases'].items() if v > 0.01)
print(f\"$v: {s['particle_steps_per_second']:.4e} particle-steps/s, {s['steps']} steps, {s['wall_time']:.2f} s ({p})\")"
  done
done
