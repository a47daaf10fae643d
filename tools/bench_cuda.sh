#!/usr/bin/env bash
# The CUDA half of the README's speed section, and the CUDA parity tests, on a machine with an NVIDIA GPU:
#   bash tools/bench_cuda.sh [--quick] [OUT_DIR]
# The kernel cache is $PCHANDS_KERNEL_CACHE if set (a second run with the same folder is the warm run), else a
# fresh temporary folder (cold: every kernel compiled, Warp's and Newton's). A step's seconds are the command's wall
# time, compiles included; its figures are what the command prints (best-of timings after a warm-up call).
# --quick: one size per family, then the parity tests, in about 8 minutes on one H100; without it, the full sizes
# (about 50 minutes).
# Writes OUT_DIR/log.txt (every step's output) and OUT_DIR/table.md (card, step, exit status, seconds, figures),
# each line as it comes.
set -u
quick=0
if [ "${1:-}" = "--quick" ]; then quick=1; shift; fi
out="${1:-out/bench_cuda}"
mkdir -p "$out"
if [ -z "${PCHANDS_KERNEL_CACHE:-}" ]; then
  PCHANDS_KERNEL_CACHE=$(mktemp -d)
  trap 'rm -rf "$PCHANDS_KERNEL_CACHE"' EXIT
fi
export PCHANDS_KERNEL_CACHE
card=$(nvidia-smi --query-gpu=name --format=csv,noheader | head -n 1)
table="$out/table.md"
: >"$out/log.txt"
printf '| card | step | exit | wall s | figures (last lines) |\n|---|---|---|---|---|\n' >"$table"
step() {
  local name=$1 limit=$2; shift 2
  local start=$SECONDS
  local text
  text=$(timeout "$limit" "$@" 2>&1)
  local rc=$? seconds=$((SECONDS - start))
  printf '== %s: %s (exit %s, %s s)\n%s\n' "$name" "$*" "$rc" "$seconds" "$text" | tee -a "$out/log.txt"
  local figures
  figures=$(printf '%s\n' "$text" | grep -v '^\s*$' | tail -n 3 | tr -s ' ' | tr '\n' ';' | sed 's/|/\//g')
  printf '| %s | %s | %s | %s | %s |\n' "$card" "$name" "$rc" "$seconds" "$figures" >>"$table"
}
cuda="--device cuda:0"
if [ "$quick" = 1 ]; then
  step warmup 60 pchands warmup $cuda
  step fk 30 pchands profile fk $cuda --batches 1000000 --no-baselines
  step render 180 pchands profile render $cuda --rays 1000000x100
  step elastic 30 pchands profile elastic $cuda --sizes 100000 --no-baselines
  step collision 30 pchands profile collision $cuda --sizes 10000000 --no-baselines
  step grasp 60 pchands profile grasp $cuda --candidates 1024
  step register 120 pchands profile register $cuda --frames 1
  step retarget 90 pchands profile retarget $cuda --manipulator allegro_hand_right
  step sim 90 pchands profile sim $cuda --worlds 4096 --steps 200
  step tests 240 python -P -m pytest -q -p no:cacheprovider --durations=8 tests/test_cuda.py
else
  step warmup 120 pchands warmup $cuda
  step tests 600 python -P -m pytest -q -p no:cacheprovider tests/test_cuda.py tests/test_primitives.py -k "cuda or Cuda"
  step fk 120 pchands profile fk $cuda --batches 10000 1000000
  step render 240 pchands profile render $cuda --rays 4096x128 1000000x100
  step elastic 120 pchands profile elastic $cuda --sizes 100000 1000000
  step collision 120 pchands profile collision $cuda --sizes 100000 10000000
  step sim 600 pchands profile sim $cuda --worlds 1 1024 4096 --steps 1000
  step grasp 300 pchands profile grasp $cuda --candidates 64 1024
  step register 300 pchands profile register $cuda
  step retarget 300 pchands profile retarget $cuda
  step capture 600 pchands profile capture $cuda
fi
cat "$table"
