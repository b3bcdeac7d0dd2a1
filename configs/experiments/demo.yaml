# Default seam demo: train the S2L2 head here, the Duff baseline with model.head=duff
# (scripts/demo_rf.py runs both). Scene: configs/data/singularity.yaml (four spheres at
# camera height in a horizontally polarizing dome; 64x64, 40 train / 6 test views).
name: demo
data:
  root: data/singularity
  generate: configs/data/singularity.yaml
model:
  head: s2l2
  pos_frequencies: 8
  dir_frequencies: 4
  width: 64
  depth: 4
  skip: 2
  view_width: 64
  background: true
  background_width: 64
  background_depth: 2
sampler:
  num_samples: 128
  box_padding: 0.02
  occupancy: true
  grid_resolution: 64
  grid_update_every: 16
  grid_warmup: 64
train:
  steps: 3000
  max_seconds: 240
  batch_rays: 4096
  lr: 5.0e-3
  lr_final: 5.0e-4
  eval_every: 0
  checkpoint_every: 250
  log_every: 20
  bare_mlp_seconds: 5
eval:
  band_degrees: 2.0
