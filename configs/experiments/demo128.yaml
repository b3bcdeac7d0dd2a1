# The default seam demo (demo.yaml) on the 128x128 variant of its scene
# (configs/data/singularity128.yaml): the same model, sampler and budget, 4x the pixels per view.
# nesp-s2l2 rf-demo --config configs/experiments/demo128.yaml --out runs/rf_demo128
name: demo128
data:
  root: data/singularity128
  generate: configs/data/singularity128.yaml
model:
  head: s2l2
  pos_frequencies: 8
  dir_frequencies: 4
  width: 64
  # 2 x 64 without a skip: the right-sized-model rule (docs/evaluation.md) on 3 seeds of this
  # demo, 300 s per head: S2L2 29.95 +- 0.34 dB against 30.04 +- 0.17 dB for 4 x 64 + skip,
  # within its 0.2 dB at 35 % fewer FLOPs per ray; both heads keep the same trunk.
  depth: 2
  skip: null
  view_width: 64
  background: true
  background_width: 64
  background_depth: 2
sampler:
  num_samples: 64          # stratified bins across the box (step ≈ 0.09 world units)
  warmup_samples: 32       # coarse bins until the first occupancy update
  box_padding: 0.02
  occupancy: true
  grid_resolution: 64
  grid_decay: 0.7          # forget early transient densities quickly (short budgets)
  grid_update_every: 32     # a quarter of the cells every 32 steps: ~4 % of a step (16: ~9 %)
  grid_warmup: 32
  grid_update_fraction: 0.25  # a random quarter of the cells per update
  early_stop_eps: 0.0      # no density-only pre-pass (see docs/radiance_field.md)
train:
  steps: 8000
  max_seconds: 300         # the budget per head; the lr schedule follows the time
  batch_rays: 1024
  lr: 5.0e-3
  lr_final: 5.0e-4
  eval_every: 0
  checkpoint_every: 250
  log_every: 20
  bare_mlp_every: 50         # interleaved bare-MLP timing -> throughput_ratio
eval:
  band_degrees: 2.0
