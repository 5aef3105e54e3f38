#!/usr/bin/env bash
# The learning path on one GPU, end to end, in one command (under 8 minutes on one GPU):
# scripted slide_cube demos -> Stage-2 replays with wrist images -> an rgb_ft policy
# trained on CUDA (bf16 autocast, channels_last encoder) -> 10 closed-loop rollouts
# with the policy's inference batched across them. Prints JSON on its last line:
# training samples/s, inference ms (batch 1 and batched), outcome counts, seconds.
#
#   bash benchmarks/gpu_smoke.sh                      # on a GPU machine
#   DEVICE=cpu SIZE=tiny EPOCHS=1 N_DEMOS=2 N_EVAL=2 PRECISION=fp32 bash benchmarks/gpu_smoke.sh
#                                                     # a dry run of the same steps on the CPU
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
DEVICE=${DEVICE:-cuda}
SIZE=${SIZE:-small}
EPOCHS=${EPOCHS:-5}
N_DEMOS=${N_DEMOS:-8}
N_EVAL=${N_EVAL:-10}
PRECISION=${PRECISION:-bf16}
DATA=${DATA:-$(mktemp -d /tmp/dexforce-gpu-smoke.XXXXXX)}
export MUJOCO_GL=${MUJOCO_GL:-egl}
dexforce() { "$PY" -m studio_ui.cli "$@"; }
last() { tail -n 1; }

t0=$(date +%s.%N)
collect=$(dexforce collect slide_cube --n "$N_DEMOS" --data-dir "$DATA" | last)
replay=$(dexforce replay --task slide_cube --label success --images --data-dir "$DATA" | last)
t1=$(date +%s.%N)
train=$(dexforce train slide_cube --data-dir "$DATA" --run smoke --observation rgb_ft \
  --size "$SIZE" --epochs "$EPOCHS" --device "$DEVICE" --precision "$PRECISION" | last)
t2=$(date +%s.%N)
evaluate=$(dexforce evaluate "$DATA/policies/smoke" --data-dir "$DATA" --n "$N_EVAL" \
  --device "$DEVICE" --batch "$N_EVAL" | last)
t3=$(date +%s.%N)

"$PY" - "$DATA/policies/smoke" "$DEVICE" "$N_EVAL" "$collect" "$replay" "$train" "$evaluate" \
  "$t0" "$t1" "$t2" "$t3" <<'PYEOF'
import json, os, sys, time
import torch
from dexforce_core.learn import load_policy

run, device, n_eval = sys.argv[1], sys.argv[2], int(sys.argv[3])
collect, replay, train, evaluate = (json.loads(s) for s in sys.argv[4:8])
t0, t1, t2, t3 = (float(x) for x in sys.argv[8:12])
policy = load_policy(run, device=device)
cfg = policy.cfg

def inference_ms(batch: int, repeats: int = 10) -> float:
    obs = {"state": torch.randn(batch, cfg.n_obs_steps, cfg.state_dim)}
    if cfg.image_shape is not None:
        obs["image"] = torch.rand(batch, cfg.n_obs_steps, *cfg.image_shape)
    policy.predict_action(obs)  # warm-up (cuDNN autotune, lazy init)
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    sync()
    start = time.perf_counter()
    for _ in range(repeats):
        policy.predict_action(obs)
    sync()
    return round(1e3 * (time.perf_counter() - start) / repeats, 2)

train_s = t2 - t1
print(json.dumps({
    "device": torch.cuda.get_device_name(0) if device.startswith("cuda") else "cpu",
    "precision": os.environ.get("PRECISION", "bf16"),
    "demos": collect.get("n"), "demos_ok": collect.get("succeeded"),
    "replays": replay.get("n"), "replays_ok": replay.get("succeeded"),
    "windows": train.get("windows"), "epochs": train.get("epochs"),
    "train_samples_per_s": round(train["windows"] * train["epochs"] / train_s, 1),
    "train_s_incl_start": round(train_s, 1),
    "inference_ms_batch1": inference_ms(1),
    f"inference_ms_batch{n_eval}": inference_ms(n_eval),
    "outcomes": {k: evaluate.get(k) for k in ("success", "partial", "failure")},
    "seconds": {"data": round(t1 - t0, 1), "train": round(t2 - t1, 1),
                "evaluate": round(t3 - t2, 1), "total": round(t3 - t0, 1)},
    "load_avg_1m": round(os.getloadavg()[0], 2),
}))
PYEOF
