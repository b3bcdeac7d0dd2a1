# The spectral evidence run (docs/spectral.md, scripts/spectral_evidence.py): a
# wavelength-conditioned field (model.spectral: PE of (lambda - 550 nm)/100 nm into the view
# branch and the background field; one S2L2 / Duff output per (ray, band)) on the 21-band seam
# scene configs/data/spectral_seam.yaml (32x32). The demo's network (4 x 64 trunk + skip,
# 64-wide view branch), a 48^3 occupancy grid for the smaller images, and a wall-clock budget
# per head. model.spectral=false trains the band-as-channel field (21 x 12 S2L2 outputs).
base: demo.yaml
name: spectral_seam
data:
  root: data/spectral_seam
  generate: configs/data/spectral_seam.yaml
model:
  pos_frequencies: 8
  depth: 4
  skip: 2
  spectral: true
sampler:
  grid_resolution: 48
  grid_decay: 0.7
  grid_update_every: 32
train:
  steps: 8000              # the cap the time budget ran under (demo.yaml has a step budget)
  max_seconds: 180
  batch_rays: 1024
  eval_every: 20
  checkpoint_every: 500
  bare_mlp_every: 0
