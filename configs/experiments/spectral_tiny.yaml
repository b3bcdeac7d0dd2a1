# Test experiment for spectral fields: trains in seconds on a CPU. A wavelength-conditioned
# S2L2 field (model.spectral: the PE of (lambda - 550 nm)/100 nm enters the view branch and
# the background field; one Stokes vector per (ray, band)) on the 3-band 16x16 preset
# configs/data/spectral_tiny.yaml (500, 550, 600 nm), generated with nesp-datagen when
# data/spectral_tiny is missing. model.spectral=false trains the band-as-channel field.
name: spectral_tiny
data:
  root: data/spectral_tiny
  generate: configs/data/spectral_tiny.yaml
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
  spectral: true
  wavelength_frequencies: 2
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
train:
  steps: 60
  max_seconds: null
  batch_rays: 512
  bands_per_ray: 1
  lr: 5.0e-3
  lr_final: 1.0e-3
  eval_every: 30
  checkpoint_every: 30
  log_every: 10
  bare_mlp_every: 10
eval:
  chunk: 4096
