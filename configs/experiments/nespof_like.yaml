# A NeSpoF-like radiance field in our own pipeline, the peer of the time-to-quality chart
# (docs/time_to_quality.md). NeSpoF (Kim et al., CVPR 2023) is a NeRF: an 8 x 256 trunk with
# the encoded position fed again at layer 4, 10 position and 4 direction frequencies, a
# 128-wide view branch, 64 coarse + 128 fine samples per ray and no empty-space skipping,
# Stokes vectors in the Duff frame, Adam at 5e-4. Here: the Duff head, the same trunk, 192
# stratified samples per ray across the box (no hierarchical resampling: at the few hundred
# steps a CPU affords in minutes, a second, fine network would halve the steps again), no
# occupancy grid, and our background field for the polarizing dome outside the box (without it
# the dome could not be fitted at all). Same scene, rays per step and clock as demo.yaml.
#   nesp-train --config configs/experiments/nespof_like.yaml --out runs/nespof_like
base: demo.yaml
name: nespof_like
model:
  head: duff
  pos_frequencies: 10
  width: 256
  depth: 8
  skip: 4
  view_width: 128
sampler:
  num_samples: 192
  warmup_samples: 192
  occupancy: false
train:
  steps: 200000
  max_seconds: 300
  batch_rays: 1024
  lr: 5.0e-4
  lr_final: 5.0e-5
  checkpoint_every: 20
  log_every: 1
  bare_mlp_every: 0
