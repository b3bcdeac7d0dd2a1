# Test experiment on a simulated polarization camera: trains in well under a minute on a CPU
# on the raw DoFP mosaics of configs/data/tiny_dofp.yaml (generated with nesp-datagen when
# data/tiny_dofp is missing) — linear-only supervision (s0, s1, s2; s3 and saturated pixels
# masked) — and is scored on the clean Stokes EXRs of the test views (mono: the mean of
# R, G, B, what the sensor sees), where s3 counts as not observed.
name: tiny_dofp
data:
  root: data/tiny_dofp
  generate: configs/data/tiny_dofp.yaml
  image_key: raw_file_path   # train on the raw mosaics ...
  eval_image_key: file_path  # ... score against the clean Stokes
model:
  head: s2l2
  pos_frequencies: 4
  dir_frequencies: 2
  width: 32
  depth: 2
  skip: 1
  view_width: 32
  background: true
  background_width: 32
  background_depth: 1
sampler:
  box_padding: 0.05
  num_samples: 32
  warmup_samples: 16
  occupancy: true
  grid_resolution: 16
  grid_decay: 0.95
  grid_update_every: 8
  grid_update_fraction: 1.0
  grid_warmup: 16
  early_stop_eps: 1.0e-4
train:
  steps: 60
  max_seconds: null
  batch_rays: 512
  lr: 5.0e-3
  lr_final: 1.0e-3
  eval_every: 30
  checkpoint_every: 20
  log_every: 10
  bare_mlp_every: 10
eval:
  chunk: 4096
