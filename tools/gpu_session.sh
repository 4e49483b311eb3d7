#!/usr/bin/env bash
# GPU session steps for the device machine (after `source .gpu/p3/setup-device.sh`).
# Stage the bundle with the extras training needs (rsl-rl's logger imports GitPython; datasets need h5py):
#   EXTRA="GitPython==3.2.1 gitdb==4.0.12 smmap==5.0.3 h5py==3.16.0" bash ../shared/gpu/prepare.sh
# Each call carries the working tree (~23 MiB tracked) plus its carry, 64 MiB in all: the last part (bundle + the
# 14 MiB Warp kernel cache) no longer fits beside the tree. Carry the cache in a call of its own first
# (`mkdir -p /root/.cache/warp && tar xJf .gpu/p3b/warp-kernel-cache.tar.xz -C /root/.cache/warp && touch
# /root/.cache/warp/.seeded`, carry [".gpu/p3b"]), then the bundle's last part with setup-device.sh (.gpu/p3a);
# later calls on the warm machine `source /tmp/setup.sh` (a copy made by the first) and carry nothing. A larger tree
# (~25 MiB tracked leaves 39 MiB beside it): PART_MB=20 bash ../shared/gpu/prepare.sh (more, smaller parts), or split
# the staged parts again, in order (`cat p1/* p2/* p3a/bundle.part* | split -b 20M -d -a 2 - bundle.part`), one part a
# call and the last beside setup-device.sh (it copies its own folder's parts into /tmp/stage, then unpacks them all).
# With D2 and its controls shipped the tracked tree is ~54 MiB, leaving ~10 MiB a call: 8 MB parts (.gpu/t00-t11 one
# per call: `mkdir -p /tmp/stage && cp .gpu/tNN/* /tmp/stage/`), the Warp cache split likewise (`split -b 8M -d -a 1
# warp-kernel-cache.tar.xz wc.part` into .gpu/wc0, .gpu/wc1: `mkdir -p /tmp/wc && cp .gpu/wcN/* /tmp/wc/`, then with
# the last one `mkdir -p /root/.cache/warp && cat /tmp/wc/wc.part* | tar xJ -C /root/.cache/warp && touch
# /root/.cache/warp/.seeded`), then .gpu/tlast (the last part + setup-device.sh). A staging call costs ~2.5 s.
# PART_MB=8 bash ../shared/gpu/prepare.sh writes such parts directly (p1..pN; move the Warp cache out of the last and
# split it as above); with the tree at ~60 MiB (D2 round 8's critic and policies) only PART_MB=4 parts fit beside it
# (~25 staging calls), or carry a part beside the 5.5 MB Warp-cache half. The machine's copy of .git can keep an older HEAD
# under the current files: start a command with QUIETWALK_GIT_REVISION=<this checkout's HEAD> so that the
# checkpoints record the revision that ran.
# The staged Warp has no CPU kernel compiler: run CPU-side steps (export, CPU tests) on the developer machine.
#   bash tools/gpu_session.sh bench            # device info, raw Newton vs env, kernels, GRF predictor -> $OUT/bench.json
#   bash tools/gpu_session.sh check            # versions + the CUDA tests (those that need no CPU Warp kernels)
#   bash tools/gpu_session.sh train SECONDS    # one resumable D1 training piece -> $OUT (light checkpoint every SNAPSHOT_S)
#     D2: PRESET=g1-quiet RUN=/tmp/qw/d2 TRAIN_ARGS="--init checkpoints/g1-flat/checkpoint.pt --grf-predictor c1_imu"
#     (the env's reset lift, reset_ground_clearance, has not run on CUDA yet: `check` first, or
#     --set env.reset_ground_clearance=0 as the D1 pieces from iteration 482 ran)
#   RUNS="d2:g1-quiet:--grf-predictor c1_imu;d1c:g1-d1-continued:" bash tools/gpu_session.sh multi SECONDS
#                                              # several resumable training pieces at once -> $OUT/checkpoint_NAME.pt
#     D2 with its sweep and controls (docs/results/d2_sweep_2026-12-21.md: six at 2,048 worlds, ~85 k steps/s
#     together on an H200, 345 iterations in three calls of 480 s; COMMON="... --max-iterations 345" on the last;
#     on an H100 three processes give ~56 k together and six ~83 k: d2_round5_2026-12-22.md):
#     NENV=2048 RUNS="d2:g1-quiet:--grf-predictor c1_imu;d2_a3e-6:g1-quiet:--grf-predictor c1_imu --alpha 3e-6;
#       d2_a3e-5:g1-quiet:--grf-predictor c1_imu --alpha 3e-5;d1c:g1-d1-continued:;cv:g1-contact-velocity:;
#       oracle:g1-quiet-oracle:" (one line, no breaks); BESIDE: a job beside them (below)
#   bash tools/gpu_session.sh train-suite SECONDS  # a piece, then the suite on its checkpoint (GPU) -> $OUT/suite
#   bash tools/gpu_session.sh dr               # DR + gait clock CUDA tests; the env with DR on vs off vs raw Newton
#   bash tools/gpu_session.sh sweep            # raw vs env at 4,096 worlds under several solver settings
#   bash tools/gpu_session.sh grf SECONDS      # GRF PINN training piece on the GPU (datasets staged in /tmp/data)
#   bash tools/gpu_session.sh explore SECONDS  # D2's critic refreshed on exploration rollouts (collect --action-std) and checked
#   bash tools/gpu_session.sh grfab SECONDS    # the C1-C5 ablation (five processes) + a warm-started long run, at once
#   bash tools/gpu_session.sh table1 SECONDS   # Table I with seeds: collect grf_walk_v7 on the device, C1-C5 x 3 seeds
#   bash tools/gpu_session.sh cache            # the Warp kernel cache (ours included) -> $OUT, for the next prepare.sh
#   bash tools/gpu_session.sh grfc             # the GRF predictor with torch.compile + CUDA graph
#   bash tools/gpu_session.sh profile          # the env step's torch ops and their device times at 4,096 worlds
#   bash tools/gpu_session.sh finish           # play metrics + walking GRF datasets (<16 MiB each) -> $OUT
#   bash tools/gpu_session.sh first            # call 1: check, bench at 4,096 + 8,192 worlds (c1 + c1_imu) -> $OUT
#   bash tools/gpu_session.sh second           # call 2: both substep modes, the compiled predictor, compile_step
set -uo pipefail
mode=${1:-bench}
RUN=${RUN:-/tmp/qw/d1}
PRESET=${PRESET:-g1-flat}
NENV=${NENV:-4096}
mkdir -p "$RUN" "$OUT"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
python -m quietwalk_warp.cli --version
compact_to_out() {
  # $RUN/checkpoint.pt -> $OUT/checkpoint_light.pt (< 10 MB: kept in git as checkpoints/PRESET/) + history.json,
  # each written beside its target and renamed, so $OUT never holds half a file
  python - <<PY
from quietwalk_warp.rl.train import compact_checkpoint, read_checkpoint
import torch, json, os
ck = compact_checkpoint(read_checkpoint("$RUN/checkpoint.pt"))
torch.save(ck, "$OUT/checkpoint_light.pt.part")
os.replace("$OUT/checkpoint_light.pt.part", "$OUT/checkpoint_light.pt")
json.dump(ck["history"], open("$OUT/history.json.part", "w"))
os.replace("$OUT/history.json.part", "$OUT/history.json")
print("light checkpoint at iteration", ck["iteration"])
PY
}
case "$mode" in
  check)
    python -c "import warp, newton, mujoco, mujoco_warp, torch; print('warp', warp.__version__, 'newton', newton.__version__, 'mujoco', mujoco.__version__, 'torch', torch.__version__, torch.version.cuda)"
    # one pytest process per file: a CUDA fault (a sticky "illegal memory access") fails only its own file's tests,
    # not every test after it, so the summary names the file it came from
    : > "$OUT/cuda_tests.txt"
    for f in tests/test_env.py tests/test_kernels_dls.py tests/test_kernels_contact_jacobian.py tests/test_kernels_impact.py \
      tests/test_kernels_capture.py tests/test_grf_train.py tests/test_env_step_graph.py tests/test_grf_closed_form.py \
      tests/test_kernels_foot_contact.py tests/test_kernels_lowest_point.py; do
      echo "== $f" >> "$OUT/cuda_tests.txt"
      timeout "${TEST_TIMEOUT:-120}" python -m pytest -q -p no:cacheprovider -k "cuda and not cpu_equals and not cpu_device" \
        "$f" 2>&1 | grep -v "^Warp CUDA error" >> "$OUT/cuda_tests.txt"
    done
    grep -E "^== |passed|failed|deselected|error|^FAILED|^ERROR" "$OUT/cuda_tests.txt" | tail -40
    ;;
  first)
    # call 1 of 2 (a fresh machine costs minutes to stage): the CUDA tests, and
    # bench at 4,096 and 8,192 worlds with both shipped PINNs (~7 min)
    TEST_TIMEOUT=200 bash "$0" check 2>&1 | grep -v "^Module" | tail -6
    COUNTS=${COUNTS:-4096,8192} BENCH_ARGS="--grf-model c1,c1_imu" timeout 330 bash "$0" bench > "$OUT/bench_log.txt" 2>&1
    python -c "import json; d=json.load(open('$OUT/bench.json')); print(d['device_name']); [print(r) for r in d['results']]; [print(r) for r in d.get('grf_predictor', [])]" || tail -20 "$OUT/bench_log.txt"
    ;;
  second)
    # call 2 (same or a fresh machine, ~7 min): both substep modes at 4,096 worlds (the random-action gap split too),
    # the compiled predictor, cfg.compile_step (the env step's op profile: `profile`)
    for mode in mujoco newton; do
      timeout 80 python -m quietwalk_warp.cli bench env --device cuda:0 --num-envs 4096 --seconds 2 \
        --env-set substep_mode=$mode --json "$OUT/bench_env_$mode.json" > /dev/null 2>&1
      python -c "import json; [print('$mode', r) for r in json.load(open('$OUT/bench_env_$mode.json'))['results']]"
    done
    GRFC_TIMEOUT=170 GRFC_ARGS="--grf-model c1,c1_imu" bash "$0" grfc > /dev/null 2>&1
    python -c "import json; d=json.load(open('$OUT/bench_grf_compiled.json')); [print(r) for r in d.get('grf_predictor', [])]" || tail -5 "$OUT/grfc_log.txt"
    # the torch side compiled inside the step graph (cfg.compile_step, opt-in; the first step compiles)
    timeout 150 python -m quietwalk_warp.cli bench env --device cuda:0 --num-envs 4096 --seconds 2 \
      --env-set compile_step=true --json "$OUT/bench_compile_step.json" > /dev/null 2>&1
    python -c "import json; [print('compile_step', r) for r in json.load(open('$OUT/bench_compile_step.json'))['results']]"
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
  train-suite)
    # a training piece, then the whole suite (all footwear x the four floors, the robustness block) on its checkpoint
    # in the same lease: the piece's progress judged without waiting for a CPU evaluation
    bash "$0" train "${2:-420}"
    timeout "${SUITE_TIMEOUT:-150}" python -m quietwalk_warp.cli eval "$RUN/checkpoint.pt" --protocol suite --device cuda:0 \
      --trials 4 --footwear barefoot skate_shoe sneaker high_heel --floors concrete wood carpet yoga_mat --out "$OUT/suite" 2>&1 | grep -v "^Module" | tail -30
    ;;
  bench)
    python -m quietwalk_warp.cli bench all --device cuda:0 --num-envs "${COUNTS:-1024,4096,8192}" --seconds 3 \
      --json "$OUT/bench.json" ${BENCH_ARGS:-} 2>&1 | tail -80
    ;;
  sweep)
    # solver settings at 4,096 worlds: raw Newton and the env under each (one JSON per setting, a line each)
    # (an earlier sweep of iterations 10/20, 5/10, 3/6 and compile_rewards: docs/bench/h100_solver_sweep_2026-12-12.json)
    IFS=';' read -r -a settings <<< "${SWEEP:-;--env-set=solver_integrator=euler;--env-set=solver_jacobian=sparse;--env-set=grf_every_substep=false}"
    i=0
    for setting in "${settings[@]}"; do
      i=$((i + 1))
      timeout 90 python -m quietwalk_warp.cli bench env --device cuda:0 --num-envs "${COUNTS:-4096}" --seconds 2 \
        --json "$OUT/sweep_$i.json" $setting > /dev/null 2>&1
      python -c "import json,sys; d=json.load(open('$OUT/sweep_$i.json')); r=d['results'][0]; print(sys.argv[1], d['env_overrides'], 'raw', r['raw_newton_steps_per_s'], 'env', r['env_steps_per_s'], 'ratio', r['env_over_raw'], 'hold', r['env_holding_over_raw'])" "$setting" || echo "$setting failed"
    done
    ;;
  cache)
    # the Warp kernel cache with our kernels compiled for this GPU: put it at ~/.cache/quietwalk-gpu/
    # warp-kernel-cache.tar.xz on the developer machine, and the next prepare.sh ships it (no compiling next time)
    tar cf - -C /root/.cache/warp . | xz -3 -T0 > "$OUT/warp-kernel-cache.tar.xz"; ls -la "$OUT/warp-kernel-cache.tar.xz"
    ;;
  grf)
    # GRF PINN training on the GPU (resumable; run again to continue). The datasets travel in carries of < 64 MiB:
    # .gpu/w (grf_walk_v1.h5 + the loss configs), .gpu/sa and .gpu/sb (grf_sim_v1.h5 split with `split -b 31m`),
    # optionally .gpu/w2 (grf_walk_v2.h5), each copied to /tmp/data by its own call first.
    # GRF_NAME=grf_tau GRF_CONFIG=/tmp/data/mass_prior_tau.json: the torque-aware variant, beside the default one
    secs=${2:-540}
    name=${GRF_NAME:-grf}
    [ -n "${GRF_DATA:-}" ] || [ -f /tmp/data/grf_sim_v1.h5 ] || { cat /tmp/data/sim.part* > /tmp/data/sim.tmp && mv /tmp/data/sim.tmp /tmp/data/grf_sim_v1.h5; }
    # grf_walk_v2.h5 (walking of the 1,202-iteration D1; carry .gpu/w2) joins when present
    walk2=$([ -f /tmp/data/grf_walk_v2.h5 ] && echo /tmp/data/grf_walk_v2.h5)
    # grf_walk_v3.h5 (walking of the 2,087-iteration D1; carry .gpu/w3) likewise
    walk3=$([ -f /tmp/data/grf_walk_v3.h5 ] && echo /tmp/data/grf_walk_v3.h5)
    # grf_walk_v5.h5 (walking of the 2,724-iteration D1; carry .gpu/w5, 62 MiB, alone) likewise
    walk5=$([ -f /tmp/data/grf_walk_v5.h5 ] && echo /tmp/data/grf_walk_v5.h5)
    # GRF_DATA="/tmp/data/grf_walk_v4.h5 /tmp/data/grf_walk_v5.h5 /tmp/data/grf_walk_v6.h5": only these files (the ones
    # that hold tau_mean and imu_acc, for GRF_CONFIG=/tmp/data/mass_prior_taumean_imu[_wrench].json; carries .gpu/w4,
    # then .gpu/w5a + w5b and .gpu/w6a + w6b, each copied by its own call and the halves joined with cat: with the
    # working tree a whole 63 MB file no longer fits a 64 MiB call), e.g. GRF_NAME=grf_imu_wrench GRF_EPOCHS=200
    # a fresh machine: continue from a run carried back in the repo (.gpu/grf/NAME/last.pt, from $OUT/NAME)
    if [ ! -f "/tmp/qw/$name/last.pt" ] && [ -f ".gpu/grf/$name/last.pt" ]; then mkdir -p "/tmp/qw/$name" && cp .gpu/grf/$name/* "/tmp/qw/$name/"; fi
    files=${GRF_DATA:-"/tmp/data/grf_sim_v1.h5 /tmp/data/grf_walk_v1.h5 $walk2 $walk3 $walk5"}
    timeout "$secs" python -m quietwalk_warp.cli train-grf $files \
      --out "/tmp/qw/$name" --epochs ${GRF_EPOCHS:-200} --batch-size 1024 --steps-per-epoch 100 --lr-decay-epochs ${GRF_DECAY:-50} \
      --config "${GRF_CONFIG:-/tmp/data/mass_prior.json}" --device cuda:0 2>&1 | grep -v "^Module" | tail -30
    mkdir -p "$OUT/$name" && cp /tmp/qw/$name/*.json /tmp/qw/$name/best.pt /tmp/qw/$name/last.pt "$OUT/$name/" 2>/dev/null
    ;;
  explore)
    # D2's critic on the rollouts PPO prices (docs/results/d2_round7_2026-12-24.md), in one call: GRF data of D1, D2
    # and the contact-velocity control at action std 0 and EXPLORE_STD (default 0.45), all footwear x floors, six
    # collects at once; c1_imu refreshed on them (warm start, its own model + loss); the refreshed critic then checked
    # in a D2 run's env at both stds (tools/critic_training_check.py) and on the files' held-out sessions.
    # -> $OUT/critic_explore.tar (best.pt, config.json, history.json, the checks and evaluations, the collect logs)
    secs=${2:-560}; std=${EXPLORE_STD:-0.45}; start=$SECONDS
    mkdir -p /tmp/data /tmp/qw/explore
    F="--footwear barefoot skate_shoe sneaker high_heel --surface concrete wood carpet yoga_mat --num-envs ${EXPLORE_NENV:-32} --seconds ${EXPLORE_SECONDS:-8} --test-worlds 4 --device cuda:0"
    i=0; cpids=()
    for pol in d1:checkpoints/g1-flat/checkpoint.pt d2:checkpoints/g1-quiet/checkpoint.pt cv:checkpoints/d2_round6/cv_w20.pt; do
      for s in 0 "$std"; do
        i=$((i+1)); f="/tmp/data/grf_explore_${pol%%:*}_std$s.h5"
        [ -f "$f" ] || OMP_NUM_THREADS=2 timeout 240 python -m quietwalk_warp.cli collect "$f" --policy "${pol#*:}" $F \
          --seed $((980 + i)) --action-std "$s" > "/tmp/qw/explore/collect_${pol%%:*}_$s.log" 2>&1 & cpids+=($!)
      done
    done
    wait "${cpids[@]}"; echo "collected in $((SECONDS - start)) s: $(ls /tmp/data/grf_explore_*.h5 | wc -l) files"
    python - > /tmp/data/c1_imu_config.json <<'PY'
import json
from quietwalk_warp.grf.train import load_checkpoint
from quietwalk_warp.models import grf_model_path
cfg = load_checkpoint(grf_model_path("c1_imu"), "cpu")[1]["config"]
print(json.dumps({"model": cfg["model"], "loss": cfg["loss"]}))
PY
    # what the two checks and the evaluation (at once, ~2.5 min, env builds included) leave; EXPLORE_CHECKS=0: no
    # checks on the device (run them on the critic brought back), the training gets the call
    checks=${EXPLORE_CHECKS:-1}; left=$((secs - (SECONDS - start) - (checks == 1 ? 170 : 15)))
    timeout "$left" python -m quietwalk_warp.cli train-grf /tmp/data/grf_explore_*.h5 --init c1_imu \
      --config /tmp/data/c1_imu_config.json --epochs ${EXPLORE_EPOCHS:-40} --batch-size 1024 --steps-per-epoch 100 \
      --lr 5e-4 --lr-decay-epochs ${EXPLORE_EPOCHS:-40} --device cuda:0 --no-tensorboard --out /tmp/qw/critic_explore 2>&1 | tail -12
    c=/tmp/qw/critic_explore
    if [ "$checks" = 1 ]; then
      for s in 0 "$std"; do
        OMP_NUM_THREADS=2 timeout 150 python tools/critic_training_check.py checkpoints/g1-flat/checkpoint.pt --config-from checkpoints/g1-quiet/checkpoint.pt \
          --grf-predictor "$c/best.pt" --grf-output peak --grf-imu-floor --num-envs 64 --seconds 4 --device cuda:0 \
          --action-std "$s" --json "$c/training_check_std$s.json" > "$c/training_check_std$s.log" 2>&1 &
      done
      OMP_NUM_THREADS=2 timeout 150 python -m quietwalk_warp.cli eval-grf "$c/best.pt" /tmp/data/grf_explore_*.h5 \
        --split test --target grf --breakdown file --no-per-mode --json "$c/eval_test.json" > "$c/eval_test.log" 2>&1 &
      wait
      for s in 0 "$std"; do echo "== training check, action std $s"; grep -A1 "^all" "$c/training_check_std$s.log"; done
      tail -12 "$c/eval_test.log"
    fi
    cp /tmp/qw/explore/*.log "$c/" && tar cf "$OUT/critic_explore.tar" -C /tmp/qw critic_explore
    ;;
  grfab)
    # the Table I ablation of GRF_CONFIG (C1..C5, one process each, same seed and data) and, beside it, GRF_LONG
    # (a warm start of GRF_INIT for GRF_LONG_EPOCHS), all resumable; GRF_DATA as for grf (default: v4 + v5 + v6)
    secs=${2:-520}
    files=${GRF_DATA:-"/tmp/data/grf_walk_v4.h5 /tmp/data/grf_walk_v5.h5 /tmp/data/grf_walk_v6.h5"}
    cfg=${GRF_CONFIG:-/tmp/data/mass_prior_taumean_imu_wrench_s001.json}
    ab=${GRF_AB:-grf_ablation_imu}
    long=${GRF_LONG:-grf_imu_long}
    for name in "$ab" "$long"; do
      if [ ! -d "/tmp/qw/$name" ] && [ -d ".gpu/grf/$name" ]; then mkdir -p /tmp/qw && cp -r ".gpu/grf/$name" "/tmp/qw/$name"; fi
    done
    common="--batch-size 1024 --config $cfg --device cuda:0"
    for v in C1 C2 C3 C4 C5; do
      OMP_NUM_THREADS=2 timeout "$secs" python -m quietwalk_warp.cli train-grf $files --out "/tmp/qw/$ab" --ablation \
        --variants $v --epochs ${GRF_AB_EPOCHS:-30} --steps-per-epoch ${GRF_AB_STEPS:-50} --lr-decay-epochs 10 $common \
        > "/tmp/qw/ab_$v.log" 2>&1 &
    done
    OMP_NUM_THREADS=2 timeout "$secs" python -m quietwalk_warp.cli train-grf $files --out "/tmp/qw/$long" \
      --init ${GRF_INIT:-c1_imu} --lr ${GRF_LONG_LR:-5e-4} --epochs ${GRF_LONG_EPOCHS:-30} --steps-per-epoch 100 \
      --lr-decay-epochs ${GRF_LONG_DECAY:-25} $common > /tmp/qw/long.log 2>&1 &
    wait
    for f in /tmp/qw/ab_*.log /tmp/qw/long.log; do echo "== $f"; grep -v "^Module" "$f" | grep -i "epoch\|error\|Traceback" | tail -3; done
    # one tar: a call brings back at most 8 files and shallow folders (more are lost);
    # best.pt + JSON of every run, last.pt of the long run (to resume it), the logs
    (cd /tmp/qw && find "$ab" "$long" \( -name "*.json" -o -name best.pt \) > /tmp/qw/files.txt \
      && ls "$long/last.pt" ab_*.log long.log >> /tmp/qw/files.txt 2>/dev/null; tar cf "$OUT/grf_runs.tar" -T /tmp/qw/files.txt)
    ls -la "$OUT/grf_runs.tar"   # here: tar xf grf_runs.tar -C .gpu/grf (resume) or -C runs/
    ;;
  table1)
    # Table I with seeds in one call: the five grf_walk_v7 files collected on the device by their recorded commands
    # (docs/results/grf_walk_v7_data.json; all five at once, into /tmp/data, kept on a warm machine), then C1..C5 x
    # SEEDS seeds of the GRF_RECIPE (train-grf --ablation --seeds --jobs, resumable in /tmp/qw/table1), then eval-grf
    # with the seed table -> $OUT/table1.json, table1.txt and table1.tar (the JSON and log of every run)
    secs=${2:-540}; start=$SECONDS
    mkdir -p /tmp/data /tmp/qw; seed=701; cpids=()
    for mode in forward backward lateral turn mixed; do
      f=/tmp/data/grf_walk_v7_$mode.h5
      [ -f "$f" ] || OMP_NUM_THREADS=2 python -m quietwalk_warp.cli collect "$f" --policy checkpoints/g1-flat/checkpoint.pt \
        --modes $mode --num-envs 16 --seconds "${COLLECT_S:-20}" --seed $seed --test-worlds 4 --device "${DEVICE:-cuda:0}" \
        --footwear barefoot skate_shoe sneaker high_heel --surface concrete wood carpet yoga_mat asphalt \
        --test-footwear barefoot skate_shoe sneaker high_heel --test-surface wood carpet yoga_mat asphalt \
        > "/tmp/qw/collect_$mode.log" 2>&1 & cpids+=($!)
      seed=$((seed + 1))
    done
    wait "${cpids[@]}" 2>/dev/null
    echo "collected in $((SECONDS - start)) s: $(ls /tmp/data/grf_walk_v7_*.h5 | wc -l) files"
    left=$((secs - (SECONDS - start) - 60))
    timeout "$left" python -m quietwalk_warp.cli train-grf /tmp/data/grf_walk_v7_*.h5 --out /tmp/qw/table1 --ablation \
      --seeds "${SEEDS:-3}" --jobs "${JOBS:-15}" --epochs "${GRF_EPOCHS:-20}" --steps-per-epoch "${GRF_STEPS:-50}" \
      --lr-decay-epochs "${GRF_DECAY:-10}" --batch-size 512 --lr 1e-3 --config "${GRF_RECIPE:-c1_peak}" --device "${DEVICE:-cuda:0}" \
      2>&1 | grep -v "^Module" | tail -40
    echo "trained by $((SECONDS - start)) s"
    python -m quietwalk_warp.cli eval-grf /tmp/qw/table1 /tmp/data/grf_walk_v7_*.h5 --breakdown --device "${DEVICE:-cuda:0}" \
      --json "$OUT/table1.json" 2>&1 | grep -v "^Module" | tee "$OUT/table1.txt" | tail -12
    (cd /tmp/qw && find table1 \( -name "*.json" -o -name train.log \) | tar cf "$OUT/table1.tar" -T -)
    ;;
  profile)
    python -m quietwalk_warp.cli bench profile --device cuda:0 --num-envs "${COUNTS:-4096}" --profile-steps 20 \
      --json "$OUT/profile.json" 2>&1 | grep -v "^Module" | tail -60
    ;;
  grfc)
    # torch.compile (inductor + triton) compiles for a minute or two on a fresh machine: the log goes to $OUT as it
    # runs, so a cut-off call still brings back how far it got (a silent step would leave nothing to see)
    timeout "${GRFC_TIMEOUT:-300}" python -m quietwalk_warp.cli bench all --device cuda:0 --num-envs 4096 --seconds 2 ${GRFC_ARGS:-} \
      --grf-compile --json "$OUT/bench_grf_compiled.json" 2>&1 | tee "$OUT/grfc_log.txt" | tail -30
    ;;
  dr)
    # domain randomization and the gait clock on CUDA: the CUDA tests of the PD latency kernel and the step graph,
    # then the env with DR on vs off (spheres, the four floors) at COUNTS worlds, timed against raw Newton
    timeout 120 python -m pytest -q -p no:cacheprovider -k cuda tests/test_env_domain_rand.py tests/test_env_step_graph.py \
      2>&1 | grep -v "^Module" | tail -4
    for on in true false; do
      timeout 100 python -m quietwalk_warp.cli bench env --device cuda:0 --num-envs "${COUNTS:-8192}" --seconds 2 \
        --env-set foot_collision=spheres --env-set 'surface=["concrete","wood","carpet","yoga_mat"]' \
        --env-set domain_rand.enabled=$on --json "$OUT/bench_dr_$on.json" > "$OUT/bench_dr_$on.log" 2>&1
      python -c "import json; [print('dr=$on', r) for r in json.load(open('$OUT/bench_dr_$on.json'))['results']]" \
        || tail -5 "$OUT/bench_dr_$on.log"
    done
    ;;
  multi)
    # several training pieces at once on the one GPU (D2, its alpha sweep and the controls: the same warm start, seed
    # and iterations), each resumable in /tmp/qw/NAME; RUNS="NAME:PRESET:ARGS;..." (ARGS beside COMMON), NENV worlds
    # each. $OUT gets checkpoint_NAME.pt (light, resumable from .gpu/multi/NAME/checkpoint.pt on a fresh machine)
    # every SNAPSHOT_S seconds and logs.tar at the end: at most 8 files come back, so at most 7 runs
    secs=${2:-480}
    common=${COMMON:-"--init checkpoints/g1-flat/checkpoint.pt --seed 1 --no-grf-compile --set env.reset_ground_clearance=0"}
    IFS=';' read -r -a runs <<< "${RUNS:?RUNS=NAME:PRESET:ARGS;...}"
    names=(); pids=()
    # BESIDE="command": one more job beside the pieces, writing under $BOUT (-> $OUT/beside.tar, the 8th file), so a
    # lease that has time for the training only still runs it: the CUDA tests (BESIDE='OUT=$BOUT bash tools/gpu_session.sh
    # check') or the paper protocol (its wall time then an upper bound: it shares the GPU with the pieces)
    export BOUT=/tmp/qw/beside; beside=""
    if [ -n "${BESIDE:-}" ]; then mkdir -p "$BOUT"; ( bash -c "$BESIDE" > "$BOUT/log.txt" 2>&1 ) & beside=$!; fi
    for spec in "${runs[@]}"; do
      IFS=':' read -r name preset args <<< "$spec"
      names+=("$name")
      mkdir -p "/tmp/qw/$name"
      # a fresh machine: the run's light checkpoint from a call of its own (the six of 7.6 MB and p3 do not fit one
      # call's 64 MiB): `mkdir -p /tmp/multi && cp -r .gpu/multi/* /tmp/multi/` with carry [".gpu/multi"]
      for carried in .gpu/multi /tmp/multi; do
        if [ ! -f "/tmp/qw/$name/checkpoint.pt" ] && [ -f "$carried/$name/checkpoint.pt" ]; then cp "$carried/$name/checkpoint.pt" "/tmp/qw/$name/"; fi
      done
      OMP_NUM_THREADS=2 PYTHONUNBUFFERED=1 python -m quietwalk_warp.cli train --preset "$preset" --num-envs "$NENV" --device "${DEVICE:-cuda:0}" \
        --run-dir "/tmp/qw/$name" --resume --time-budget "$secs" --no-progress $common $args > "/tmp/qw/$name.log" 2>&1 &
      pids+=($!)
    done
    snap_all() {
      for name in "${names[@]}"; do
        [ -f "/tmp/qw/$name/checkpoint.pt" ] && RUN="/tmp/qw/$name" OUTC="$OUT/checkpoint_$name.pt" python - <<'PY' > /dev/null 2>&1
import os, torch
from quietwalk_warp.rl.train import compact_checkpoint, read_checkpoint
ck = compact_checkpoint(read_checkpoint(os.environ["RUN"] + "/checkpoint.pt"))
torch.save(ck, os.environ["OUTC"] + ".part")
os.replace(os.environ["OUTC"] + ".part", os.environ["OUTC"])
PY
      done
      (cd /tmp/qw && tar cf "$OUT/logs.tar.part" "${names[@]/%/.log}" && mv "$OUT/logs.tar.part" "$OUT/logs.tar")
    }
    ( while sleep "${SNAPSHOT_S:-90}"; do snap_all; done ) &
    snapshots=$!
    ( sleep 150; nvidia-smi --query-gpu=memory.used,utilization.gpu --format=csv,noheader 2>/dev/null ) &
    wait "${pids[@]}"
    kill "$snapshots" 2>/dev/null; wait "$snapshots" 2>/dev/null
    snap_all
    if [ -n "$beside" ]; then wait "$beside"; tar cf "$OUT/beside.tar" -C "$BOUT" . && tail -15 "$BOUT/log.txt"; fi
    for name in "${names[@]}"; do echo "== $name"; grep -v "^Module\|Could not find git\|linesearch\|warn_overflow" "/tmp/qw/$name.log" | tail -4; done
    ;;
  train)
    secs=${2:-480}
    # a fresh machine: continue from the light checkpoint carried in the repo, if any (CARRIED=.gpu/scratch for a
    # from-scratch run kept apart from the shipped D1's chain: RUN=/tmp/qw/scratch CARRIED=.gpu/scratch ... train 280)
    # (a carried .gpu/run/PRESET/checkpoint.pt first, else the compact one kept in git under checkpoints/)
    for carried in ${CARRIED:-.gpu/run} checkpoints; do
      if [ ! -f "$RUN/checkpoint.pt" ] && [ -f "$carried/$PRESET/checkpoint.pt" ]; then cp "$carried/$PRESET/checkpoint.pt" "$RUN/"; fi
    done
    # LAUNCH="python -m torch.distributed.run --standalone --nproc_per_node=1 -m quietwalk_warp.cli train --distributed":
    # the same piece through torchrun and rsl-rl's NCCL path (#8's one-GPU run)
    # a lease can end mid-call (device time spent, a machine taken back): the compact checkpoint reaches $OUT every
    # SNAPSHOT_S seconds while training runs, so a killed call still brings back its last atomic checkpoint
    ( while sleep "${SNAPSHOT_S:-60}"; do [ -f "$RUN/checkpoint.pt" ] && compact_to_out > /dev/null 2>&1; done ) &
    snapshots=$!
    ${LAUNCH:-python -m quietwalk_warp.cli train} --preset "$PRESET" --num-envs "$NENV" --device cuda:0 --run-dir "$RUN" \
      --resume --time-budget "$secs" ${TRAIN_ARGS:-} 2>&1 | grep -v "^Module\|Could not find git" | tail -80
    kill "$snapshots" 2>/dev/null; wait "$snapshots" 2>/dev/null
    compact_to_out
    # (export runs on the developer machine: the staged Warp has no CPU kernel compiler)
    ;;
esac
ls -la "$OUT"
