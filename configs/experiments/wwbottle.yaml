# A real capture: PIR-VPR's wwbottle (a transparent bottle on a table, a wall behind; 60 colour
# views at the camera's own 612 x 512, one 8-bit JPEG per polarizer angle, IDR cameras). It has
# no licence: it is fetched, never committed (docs/real_capture.md says where it comes from and
# how to fetch it). The data path is one argument:
#   nesp-train --config configs/experiments/wwbottle.yaml data.root=<the wwbottle folder>
# Its field is the demo's (positional encoding); wwbottle_planes.yaml is the same with coarse
# factorized planes, +0.5 dB at 15 minutes and +1.2 dB at 60 (docs/real_capture.md).
# Every setting that differs from the demo (demo.yaml), and why:
base: demo.yaml
name: wwbottle
data:
  root: data/wwbottle
  generate: null             # real data: nothing to render
  format: angles             # folders I-00/ I-45/ I-90/ I-135/ of polarizer-angle images
  format_options:
    response: srgb           # 8-bit JPEGs of an ordinary camera: sRGB-coded (docs/formats.md)
    holdout_every: 8         # the LLFF hold, the project's own split: views 0, 8, ..., 56 test
sampler:
  # The table, the wall and the other objects lie outside the unit sphere the IDR cameras
  # normalize to: the scene is unbounded (mip-NeRF 360's contraction, docs/radiance_field.md)
  contraction: inf
train:
  # A time budget: the targets are stated per 15 and 60 minutes of training on 2 cores
  # (nesp-train ... train.max_seconds=3600 for the hour), the steps are not the limit
  max_seconds: 900
  steps: 10000000
  # ... counted in this process's CPU time: with one thread per head (the two heads side by
  # side on the 2 cores), a run gets its whole budget even when a third job shares the cores
  clock: process
  snapshot_seconds: [120, 300, 900, 1800, 3600]
  checkpoint_every: 1000
  bare_mlp_every: 0          # no interleaved bare-network timing: the clock is training only
eval:
  # 612 x 512 views are rendered in chunks of 1024 rays: 2.5-3.3x faster per sample than the
  # default 16384 on one CPU thread (the activations stay in cache); the same images to float
  # rounding (2e-7 of s0 up to 2)
  chunk: 1024
