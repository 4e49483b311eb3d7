#!/usr/bin/env bash
# GPU session steps for the device machine (after `source .gpu/p3/setup-device.sh`).
# Stage the bundle with the extras training needs (rsl-rl's logger imports GitPython; datasets need h5py):
#   EXTRA="GitPython==3.2.1 gitdb==4.0.12 smmap==5.0.3 h5py==3.16.0" bash ../shared/gpu/prepare.sh
# The staged Warp has no CPU kernel compiler: run CPU-side steps (export, CPU tests) on the developer machine.
#   bash scripts/gpu_session.sh bench            # device info, raw Newton vs env, kernels, GRF predictor -> $OUT/bench.json
#   bash scripts/gpu_session.sh check            # versions + the CUDA tests (those that need no CPU Warp kernels)
#   bash scripts/gpu_session.sh train SECONDS    # one resumable D1 training piece -> $OUT (light checkpoint, export)
#   bash scripts/gpu_session.sh finish           # play metrics + walking GRF datasets (<16 MiB each) -> $OUT
set -uo pipefail
mode=${1:-bench}
RUN=${RUN:-/tmp/qw/d1}
PRESET=${PRESET:-g1-flat}
NENV=${NENV:-4096}
mkdir -p "$RUN" "$OUT"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
python -m quietwalk_warp.cli --version
case "$mode" in
  check)
    python -c "import warp, newton, mujoco, mujoco_warp, torch; print('warp', warp.__version__, 'newton', newton.__version__, 'mujoco', mujoco.__version__, 'torch', torch.__version__, torch.version.cuda)"
    timeout "${TEST_TIMEOUT:-200}" python -m pytest -q -p no:cacheprovider -k "cuda and not cpu_equals and not cpu_device" \
      tests/test_env.py tests/test_kernels_dls.py tests/test_kernels_contact_jacobian.py tests/test_kernels_impact.py \
      tests/test_kernels_capture.py 2>&1 | tee "$OUT/cuda_tests.txt" | tail -25
    ;;
  finish)
    CK="$RUN/checkpoint.pt"
    python -m quietwalk_warp.cli play "$CK" --device cuda:0 --num-envs 256 --seconds 20 --json "$OUT/play_d1.json" 2>&1 | tail -20
    i=0
    for modes in "forward backward" "lateral turn" "mixed"; do
      i=$((i + 1))
      python -m quietwalk_warp.cli collect "$OUT/grf_walk_$i.h5" --policy "$CK" --modes $modes --device cuda:0 \
        --num-envs ${COLLECT_WORLDS:-12} --seconds 20 --seed $((100 * i)) --footwear barefoot sneaker skate_shoe \
        --surface flat concrete carpet --test-footwear high_heel --test-surface wood 2>&1 | grep -v "linesearch\|warn_overflow" | tail -8
    done
    ;;
  bench)
    python -m quietwalk_warp.cli bench all --device cuda:0 --num-envs "${COUNTS:-1024,4096,8192}" --seconds 3 \
      --json "$OUT/bench.json" ${BENCH_ARGS:-} 2>&1 | tail -80
    ;;
  train)
    secs=${2:-480}
    # a fresh machine: continue from the light checkpoint carried in the repo, if any
    if [ ! -f "$RUN/checkpoint.pt" ] && [ -f ".gpu/run/$PRESET/checkpoint.pt" ]; then cp ".gpu/run/$PRESET/checkpoint.pt" "$RUN/"; fi
    python -m quietwalk_warp.cli train --preset "$PRESET" --num-envs "$NENV" --device cuda:0 --run-dir "$RUN" \
      --resume --time-budget "$secs" ${TRAIN_ARGS:-} 2>&1 | grep -v "^Module\|Could not find git" | tail -80
    python - <<PY
from quietwalk_warp.rl.train import read_checkpoint
import torch, json
ck = read_checkpoint("$RUN/checkpoint.pt")
ck.pop("env_state", None)
torch.save(ck, "$OUT/checkpoint_light.pt")
json.dump(ck["history"], open("$OUT/history.json", "w"))
print("light checkpoint at iteration", ck["iteration"])
PY
    # (export runs on the developer machine: the staged Warp has no CPU kernel compiler)
    ;;
esac
ls -la "$OUT"
