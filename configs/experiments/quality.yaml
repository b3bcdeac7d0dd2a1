# Larger, slower experiment on the default seam scene (a step budget, as the demo: 20k steps of
# 4096 rays; about an hour per head on an idle 2-core CPU, minutes on a GPU with train.device=auto).
base: demo.yaml
name: quality
model:
  pos_frequencies: 10
  width: 128
  depth: 6
  skip: 3
sampler:
  num_samples: 160
  warmup_samples: 48
  grid_resolution: 96
  grid_decay: 0.9
  grid_update_fraction: 1.0
  grid_warmup: 128
  early_stop_eps: 1.0e-4
train:
  steps: 20000
  batch_rays: 4096
  lr_final: 2.0e-4
  eval_every: 2000
  checkpoint_every: 1000
  log_every: 50
