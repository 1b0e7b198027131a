#!/usr/bin/env bash
# Side-by-side benchmark of eddy and salva (../shared/peers/salva-bench) on the peers' dam breaks,
# in one run, alternating the two programs, REPS times per case; prints the medians and the ratio.
# Optional: needs the peers folder of the development workspace (SALVA_BENCH=path overrides).
#   bench/compare-salva.sh                 # dam3d 100k, 1 thread (the issue's headline case)
#   CASES="dam2d 10000 500;dam3d 20000 60;dam3d 100000 15" THREADS="1 2" REPS=5 bench/compare-salva.sh
set -euo pipefail
cd "$(dirname "$0")/.."
SRC=${SALVA_BENCH:-../shared/peers/salva-bench}
WORK=${WORK:-/tmp/eddy-salva-bench}
REPS=${REPS:-3}
THREADS=${THREADS:-1}
CASES=${CASES:-"dam3d 100000 15"}
[[ -d "$SRC" ]] || { echo "salva-bench not found at $SRC (set SALVA_BENCH)"; exit 1; }
mkdir -p "$WORK"
cp -r "$SRC/." "$WORK/"
(cd "$WORK" && cargo build --release --quiet)
cargo build --release --quiet -p eddy-cli
EDDY=./target/release/eddy
SALVA="$WORK/target/release/salva-bench"
LOG=$(mktemp)
echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
IFS=';' read -r -a case_list <<< "$CASES"
for c in "${case_list[@]}"; do
  read -r scene n steps <<< "$c"
  for t in $THREADS; do
    for _ in $(seq "$REPS"); do
      RAYON_NUM_THREADS=$t "$SALVA" --scene "$scene" --n "$n" --steps "$steps" --warmup 10 | sed 's/^RESULT/RESULT peer=salva/' | tee -a "$LOG"
      "$EDDY" bench --scene "$scene" --particles "$n" --steps "$steps" --threads "$t" | grep '^RESULT' | sed 's/^RESULT/RESULT peer=eddy/' | tee -a "$LOG"
    done
  done
done
python3 - "$LOG" <<'PY'
import sys, statistics, collections
runs = collections.defaultdict(list)
for line in open(sys.argv[1]):
    if not line.startswith("RESULT "):
        continue
    kv = dict(p.split("=", 1) for p in line.split()[1:])
    runs[(kv["scene"], int(kv["n"]), kv["threads"], kv["peer"])].append(float(kv["pps"]))
print("\nscene        n  threads  salva pps (median)  eddy pps (median)  eddy/salva")
for (scene, n, threads) in sorted({(s, n, t) for s, n, t, _ in runs}):
    s = statistics.median(runs[(scene, n, threads, "salva")])
    e = statistics.median(runs[(scene, n, threads, "eddy")])
    print(f"{scene:7} {n:7} {threads:>7}  {s:18.3e}  {e:17.3e}  {e / s:9.1f}x")
PY
