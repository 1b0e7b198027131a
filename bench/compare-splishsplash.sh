#!/usr/bin/env bash
# Side-by-side benchmark of eddy's DFSPH and SPlisHSPlasH's (the pySPlisHSPlasH wheel from PyPI,
# C++ with OpenMP) on the peers' 3D dam break, in one run: the two alternate REPS times (the
# order swapping every repetition), each timing the steps of the first WINDOW simulated seconds;
# prints the medians of simulated seconds per wall second and the median of the paired ratios.
# Installs pysplishsplash into a virtual environment under WORK on its first run (PyPI).
#   bench/compare-splishsplash.sh                               # 100k, 2 threads, 5 pairs
#   N=20000 THREADS=1 REPS=3 bench/compare-splishsplash.sh
#   BOUNDARY=bender2019 bench/compare-splishsplash.sh           # SPlisHSPlasH with volume maps
#   CFL_FACTOR=1.25 bench/compare-splishsplash.sh               # SPlisHSPlasH at eddy's CFL number
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${WORK:-/tmp/eddy-splishsplash-bench}
N=${N:-100000}
THREADS=${THREADS:-2}
REPS=${REPS:-5}
WINDOW=${WINDOW:-0.2}
BOUNDARY=${BOUNDARY:-akinci2012}
CFL_FACTOR=${CFL_FACTOR:-1}
VERSION=${SPLISHSPLASH_VERSION:-2.19.0}
mkdir -p "$WORK"
installed=$("$WORK/venv/bin/pip" show pysplishsplash 2>/dev/null || true)
if [[ "$installed" != *"Version: $VERSION"* ]]; then
  python3 -m venv "$WORK/venv"
  "$WORK/venv/bin/pip" install --quiet "pysplishsplash==$VERSION"
fi
cargo build --release --quiet -p eddy-cli
EDDY=./target/release/eddy
LOG=$(mktemp)
echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); eddy $(git rev-parse --short HEAD 2>/dev/null || echo '?'), pysplishsplash $VERSION"
peer() {
  OMP_NUM_THREADS=$THREADS "$WORK/venv/bin/python" bench/splishsplash/dam3d.py --n "$N" --window "$WINDOW" --boundary "$BOUNDARY" --cfl-factor "$CFL_FACTOR" | tee -a "$LOG"
}
ours() {
  "$EDDY" bench --scene dam3d --particles "$N" --method dfsph --window "$WINDOW" --warmup 0 --threads "$THREADS" \
    | grep '^RESULT' | sed 's/^RESULT/RESULT peer=eddy/' | tee -a "$LOG"
}
for r in $(seq "$REPS"); do
  if (( r % 2 )); then peer; ours; else ours; peer; fi
done
python3 - "$LOG" <<'PY'
import sys, statistics
runs = {"eddy": [], "splishsplash": []}
for line in open(sys.argv[1]):
    if line.startswith("RESULT "):
        kv = dict(p.split("=", 1) for p in line.split()[1:])
        runs[kv["peer"]].append(kv)
def col(peer, key):
    return [float(kv[key]) for kv in runs[peer]]
ratios = [e / s for e, s in zip(col("eddy", "sim_per_wall"), col("splishsplash", "sim_per_wall"))]
print("\npeer            fluid  steps  density/divergence iters  sim/wall (median)  pps (median)")
for peer in ("splishsplash", "eddy"):
    kv = runs[peer][0]
    print(f"{peer:13} {int(kv['n']):7} {int(kv['steps']):6}  {float(kv['density_iters']):10.2f} / {float(kv['divergence_iters']):5.2f}"
          f"  {statistics.median(col(peer, 'sim_per_wall')):17.5f}  {statistics.median(col(peer, 'pps')):12.3e}")
print("eddy / SPlisHSPlasH, per pair: " + ", ".join(f"{r:.2f}" for r in ratios))
print(f"median of the paired ratios: {statistics.median(ratios):.2f}x")
PY
