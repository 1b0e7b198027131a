#!/usr/bin/env bash
# eddy against the talk's Python versions (numpy all pairs, numpy + scipy cKDTree, JAX jit +
# vmap): checks that they agree with eddy, then times them. Makes its own virtual environment
# (bench/python/.venv) with the pinned versions below on the first run.
#   bench/python/run.sh                 # agreement check, then the timings and the plot
#   bench/python/run.sh --check-only    # the agreement check alone
set -euo pipefail
cd "$(dirname "$0")/../.."
VENV=bench/python/.venv
if [[ ! -x "$VENV/bin/python" ]]; then
  python3 -m venv "$VENV"
  # JAX for the GPU where an NVIDIA driver is present (the "JAX GPU" row), for the CPU otherwise.
  if command -v nvidia-smi > /dev/null && nvidia-smi > /dev/null 2>&1; then JAX="jax[cuda12]==0.10.2"; else JAX="jax[cpu]==0.10.2"; fi
  "$VENV/bin/pip" install --quiet numpy==2.4.6 scipy==1.17.1 "$JAX" matplotlib==3.11.2
fi
cargo build --release --quiet -p eddy-cli
exec "$VENV/bin/python" bench/python/compare.py "$@"
