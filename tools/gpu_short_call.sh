#!/usr/bin/env bash
# One short lease's worth (after `source .gpu/p3/setup-device.sh`): Table I with seeds (gpu_session.sh table1,
# TABLE1_S seconds) and, beside it, the paper evaluation protocol of the shipped D1 and the round-2 D2 at alpha 3e-6
# at its default 5 trials (its wall time an upper bound: it shares the GPU), then a raw-Newton vs env baseline at 4,096
# worlds. -> $OUT: table1.{json,txt,tar}, paper.tar + paper.log, bench.json + bench.log (6 files: a call brings back 8)
set -uo pipefail
mkdir -p "$OUT" /tmp/ev
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
python -m quietwalk_warp.cli --version
( S=$SECONDS; python -m quietwalk_warp.cli eval checkpoints/g1-flat/checkpoint.pt checkpoints/d2_round2/d2_a3e-6.pt \
    --protocol paper --device cuda:0 --out /tmp/ev/paper > "$OUT/paper.log" 2>&1
  echo "paper protocol: $((SECONDS - S)) s wall (beside table1)" >> "$OUT/paper.log"
  tar cf "$OUT/paper.tar" -C /tmp/ev paper ) &
paper=$!
bash "$(dirname "$0")/gpu_session.sh" table1 "${TABLE1_S:-420}"
wait "$paper"; tail -3 "$OUT/paper.log"
timeout 120 python -m quietwalk_warp.cli bench env --device cuda:0 --num-envs 4096 --seconds 2 --json "$OUT/bench.json" \
  > "$OUT/bench.log" 2>&1; tail -5 "$OUT/bench.log"
