#!/usr/bin/env bash
# usage: experiments/lerobot_act_closed_loop.sh TASK  (record 50 canonical demos, lerobot-train ACT 6000 steps on CPU, evaluate bare + EquiTac)
set -euo pipefail
cd /work/main
task="$1"
rm -rf "out/lerobot/ds_$task" "out/lerobot/act_$task"
time .venv-lerobot/bin/equitac record-dataset "$task" --episodes 50 --root "out/lerobot/ds_$task"
time .venv-lerobot/bin/lerobot-train --dataset.repo_id="equitac/$task" --dataset.root="out/lerobot/ds_$task" \
  --policy.type=act --policy.device=cpu --policy.push_to_hub=false --wandb.enable=false \
  --output_dir="out/lerobot/act_$task" --steps=6000 --batch_size=16 --save_freq=6000 --log_freq=100 --num_workers=0 \
  --policy.chunk_size=20 --policy.n_action_steps=20 --policy.dim_model=256 --policy.dim_feedforward=1024 --seed=0
time .venv-lerobot/bin/equitac bench closed-loop --tasks "$task" --base "lerobot:out/lerobot/act_$task/checkpoints/last/pretrained_model" \
  --equitac-bundle "out/closed_loop_full/models/$task/bundle_normals" --out-dir "out/lerobot/eval_${task}_act" \
  --json "out/lerobot/${task}_act.json"
