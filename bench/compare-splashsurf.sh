#!/usr/bin/env bash
# Surface reconstruction of one 3D frame of about a million particles: eddy's colour field and
# marching cubes (`eddy-bench surface`, the code `eddy mesh` runs) beside splashsurf
# (https://github.com/InteractiveComputerGraphics/splashsurf) on the same PLY and the same
# settings: support radius 2·dx (splashsurf: smoothing length 2 particle radii), grid spacing
# dx/2 (cube size 1 particle radius), iso-level 0.5, normals on. Runs alternate; medians.
#
#   bench/compare-splashsurf.sh            # REPS=3, THREADS=all cores
#   REPS=5 THREADS=1 bench/compare-splashsurf.sh
#
# Installs splashsurf with `cargo install` into target/peers/ the first time (network needed
# once), and writes the test frame with `eddy run` (drop-into-pool-3d at spacing 0.0068 m:
# 995,750 particles, a pool and a ball).
set -euo pipefail
cd "$(dirname "$0")/.."
REPS=${REPS:-3}
THREADS=${THREADS:-$(nproc)}
DX=0.0068
WORK=target/surface-bench
SPLASHSURF=target/peers/bin/splashsurf
if [ ! -x "$SPLASHSURF" ]; then
  cargo install splashsurf --version 0.14.1 --root target/peers
fi
cargo build --release -q -p eddy-cli -p eddy-bench
if [ ! -f "$WORK/frames/frame_00000.ply" ]; then
  target/release/eddy run --preset drop-into-pool-3d --set particles.spacing=$DX --set duration=0.0001 \
    --set "output.formats=['ply']" --set output.video=false --out "$WORK" --quiet
fi
FRAME="$WORK/frames/frame_00000.ply"
R=$(python3 -c "print($DX/2)")
eddy_times=(); splash_times=()
for rep in $(seq "$REPS"); do
  line=$(target/release/eddy-bench surface "$FRAME" --spacing $DX --reps 1 --threads "$THREADS" | grep RESULT)
  echo "$line"
  eddy_times+=("$(echo "$line" | sed -E 's/.* secs=([0-9.]+).*/\1/')")
  log=$("$SPLASHSURF" reconstruct "$FRAME" -r "$R" -l 2.0 -c 1.0 -t 0.5 --normals=on -n "$THREADS" -o "$WORK/splashsurf.obj" 2>&1)
  recon=$(echo "$log" | grep -E "surface reconstruction subdomain-grid:" | sed -E 's/.*total: ([0-9.]+)s.*/\1/')
  post=$(echo "$log" | grep -E "^\S+ +postprocessing:|\] +postprocessing:" | sed -E 's/.*total: ([0-9.]+)s.*/\1/')
  tris=$(echo "$log" | grep -oE "Writing mesh with [0-9]+ vertices and [0-9]+ cells" | sed -E 's/.* and ([0-9]+) cells/\1/')
  total=$(python3 -c "print(round($recon + ${post:-0}, 3))")
  echo "RESULT tool=splashsurf threads=$THREADS secs=$total triangles=$tris (reconstruction $recon s + normals ${post:-0} s)"
  splash_times+=("$total")
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
e=$(median "${eddy_times[@]}"); s=$(median "${splash_times[@]}")
echo "median over $REPS: eddy $e s, splashsurf $s s, splashsurf/eddy = $(python3 -c "print(round($s/$e, 2))")"
