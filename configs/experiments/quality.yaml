# Larger, slower experiment on the default seam scene (no time budget: 20k steps of 4096
# rays; about an hour per head on an idle 2-core CPU, minutes on a GPU with train.device=auto).
name: quality
data:
  root: data/singularity
  generate: configs/data/singularity.yaml
model:
  head: s2l2
  pos_frequencies: 10
  dir_frequencies: 4
  width: 128
  depth: 6
  skip: 3
  view_width: 64
  background: true
  background_width: 64
  background_depth: 2
sampler:
  num_samples: 160
  warmup_samples: 48
  box_padding: 0.02
  occupancy: true
  grid_resolution: 96
  grid_decay: 0.9
  grid_update_every: 16
  grid_update_fraction: 1.0
  grid_warmup: 128
  early_stop_eps: 1.0e-4
train:
  steps: 20000
  max_seconds: null
  batch_rays: 4096
  lr: 5.0e-3
  lr_final: 2.0e-4
  eval_every: 2000
  checkpoint_every: 1000
  log_every: 50
  bare_mlp_every: 50         # interleaved bare-MLP timing -> throughput_ratio
eval:
  band_degrees: 2.0
