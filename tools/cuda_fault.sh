#!/usr/bin/env bash
# Where the sticky CUDA "illegal memory access" of the GRF predictor's CUDA-graph tests comes from: each test alone,
# then the pair, with CUDA_LAUNCH_BLOCKING=1 so the fault is reported at the launch that makes it (-> $OUT/fault.txt);
# then the per-file CUDA tests (gpu_session.sh check; CHECK=0 leaves them out). Run on the device after `source .gpu/p3/setup-device.sh`.
set -uo pipefail
mkdir -p "$OUT"
for sel in "test_predictor_cuda_graph_matches_eager" "test_compiled_predictor_cuda_graph_matches_eager" \
  "cuda_graph_matches_eager"; do
  echo "== $sel (alone: a fresh process)"
  CUDA_LAUNCH_BLOCKING=1 timeout "${FAULT_TIMEOUT:-200}" python -m pytest -q -p no:cacheprovider -x \
    tests/test_grf_train.py -k "$sel" 2>&1 | grep -v "^Module\|^Warp CUDA error" | tail -40
done > "$OUT/fault.txt"
grep -E "^== |passed|failed|Error" "$OUT/fault.txt" | head -20
[ "${CHECK:-1}" = 0 ] || bash "$(dirname "$0")/gpu_session.sh" check
