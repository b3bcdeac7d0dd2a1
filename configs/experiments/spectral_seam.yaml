# The spectral evidence run (docs/spectral.md, scripts/spectral_evidence.py): a
# wavelength-conditioned field (model.spectral: PE of (lambda - 550 nm)/100 nm into the view
# branch and the background field; one S2L2 / Duff output per (ray, band)) on the 21-band seam
# scene configs/data/spectral_seam.yaml (32x32). The demo's network (4 x 64 trunk + skip,
# 64-wide view branch), a 48^3 occupancy grid for the smaller images, and a wall-clock budget
# per head. model.spectral=false trains the band-as-channel field (21 x 12 S2L2 outputs).
name: spectral_seam
data:
  root: data/spectral_seam
  generate: configs/data/spectral_seam.yaml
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
  spectral: true
  wavelength_frequencies: 4
sampler:
  num_samples: 64
  warmup_samples: 32
  box_padding: 0.02
  occupancy: true
  grid_resolution: 48
  grid_decay: 0.7
  grid_update_every: 32
  grid_warmup: 32
  grid_update_fraction: 0.25
train:
  steps: 8000
  max_seconds: 180
  batch_rays: 1024
  bands_per_ray: 1
  lr: 5.0e-3
  lr_final: 5.0e-4
  eval_every: 20
  checkpoint_every: 500
  log_every: 20
  bare_mlp_every: 0
eval:
  band_degrees: 2.0
