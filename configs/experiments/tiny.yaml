# Test experiment: trains in well under a minute on a CPU. Generates its dataset with
# nesp-datagen (configs/data/tiny.yaml: 24x24, 6 train / 2 test views) when data/tiny is missing.
base: demo.yaml
name: tiny
data:
  root: data/tiny
  generate: configs/data/tiny.yaml
model:
  pos_frequencies: 4
  dir_frequencies: 2
  width: 32
  skip: 1
  view_width: 32
  background_width: 32
  background_depth: 1
sampler:
  box_padding: 0.05
  num_samples: 32
  warmup_samples: 16
  grid_resolution: 16
  grid_decay: 0.95
  grid_update_every: 8
  grid_update_fraction: 1.0
  grid_warmup: 16
  early_stop_eps: 1.0e-4
train:
  steps: 60
  batch_rays: 512
  lr_final: 1.0e-3
  eval_every: 30
  checkpoint_every: 20
  log_every: 10
  bare_mlp_every: 10
eval:
  chunk: 4096
