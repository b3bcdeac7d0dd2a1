# Test experiment for spectral fields: trains in seconds on a CPU. A wavelength-conditioned
# S2L2 field (model.spectral: the PE of (lambda - 550 nm)/100 nm enters the view branch and
# the background field; one Stokes vector per (ray, band)) on the 3-band 16x16 preset
# configs/data/spectral_tiny.yaml (500, 550, 600 nm), generated with nesp-datagen when
# data/spectral_tiny is missing. model.spectral=false trains the band-as-channel field.
base: tiny.yaml
name: spectral_tiny
data:
  root: data/spectral_tiny
  generate: configs/data/spectral_tiny.yaml
model:
  spectral: true
  wavelength_frequencies: 2
sampler:
  early_stop_eps: 0.0  # no density-only pre-pass (as this preset always had; tiny.yaml's is 1e-4)
train:
  checkpoint_every: 30
