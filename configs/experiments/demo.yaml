# Default seam demo: train the S2L2 head here, the Duff baseline with model.head=duff
# (scripts/demo_rf.py runs both, side by side, one CPU thread each). Scene:
# configs/data/singularity.yaml (four spheres at camera height in a horizontally polarizing
# dome; 64x64, 52 train / 2 val / 6 test views).
name: demo
data:
  root: data/singularity
  generate: configs/data/singularity.yaml
model:
  head: s2l2
  # Tuned for time to quality (docs/time_to_quality.md has each lever's measured effect):
  # 6 position frequencies (8: -1.9 dB, 7: -0.7 dB at 90 s), 256 rays per step (1024: -2.6
  # dB), a cosine lr schedule (+0.5 dB) and an occupancy grid that forgets faster (decay 0.3,
  # refreshed every 16 steps: +1.7 dB over 0.7 / 32).
  pos_frequencies: 6
  dir_frequencies: 4
  width: 64
  # 2 hidden layers of 64 without a skip, for both heads: the smallest trunk the
  # right-sized-model rule keeps on this demo (docs/evaluation.md has the seeds, budgets and
  # PSNRs it compared). These are also the schema's defaults (ExperimentConfig()).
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
  grid_decay: 0.3          # forget the early fog within a few refreshes
  grid_update_every: 16     # a random quarter of the cells every 16 steps
  grid_warmup: 32
  grid_update_fraction: 0.25  # a random quarter of the cells per update
  early_stop_eps: 0.0      # no density-only pre-pass (see docs/radiance_field.md)
train:
  # A step budget, with the lr schedule over the steps: the run (metrics, figure) depends on
  # this file and the seed only, not on the machine's speed (docs/seam.md). 4000 steps take
  # about 2 minutes per head on this project's 2-core CPU (one thread each, side by side).
  steps: 4000
  max_seconds: null
  batch_rays: 256
  lr: 5.0e-3
  lr_final: 5.0e-4
  lr_schedule: cosine
  eval_every: 0
  checkpoint_every: 250
  log_every: 20
  bare_mlp_every: 50         # interleaved bare-MLP timing -> throughput_ratio
eval:
  band_degrees: 2.0
