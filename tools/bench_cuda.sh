#!/usr/bin/env bash
# The CUDA half of the README's speed section, and the CUDA parity tests, on a machine with an NVIDIA GPU:
#   bash tools/bench_cuda.sh [OUT_DIR]     (each step has its own time limit; results are also written to OUT_DIR)
set -u
out="${1:-out/bench_cuda}"
mkdir -p "$out"
step() { local name=$1 limit=$2; shift 2; echo "== $name"; timeout "$limit" "$@" 2>&1 | tee "$out/$name.txt"; }
nvidia-smi -L | tee "$out/card.txt"
step tests 600 python -m pytest -q -p no:cacheprovider tests/test_cuda.py tests/test_primitives.py -k "cuda or Cuda"
step fk 120 pchands profile fk --device cuda:0 --batches 10000 1000000
step render 240 pchands profile render --device cuda:0 --rays 4096x128 1000000x100
step elastic 120 pchands profile elastic --device cuda:0 --sizes 100000 1000000
step collision 120 pchands profile collision --device cuda:0 --sizes 100000 10000000
step sim 600 pchands profile sim --device cuda:0 --worlds 1 1024 4096 --steps 1000
step grasp 300 pchands profile grasp --device cuda:0 --candidates 64 1024
step register 300 pchands profile register --device cuda:0
step retarget 300 pchands profile retarget --device cuda:0
step capture 600 pchands profile capture --device cuda:0
