# Test experiment on a simulated polarization camera: trains in well under a minute on a CPU
# on the raw DoFP mosaics of configs/data/tiny_dofp.yaml (generated with nesp-datagen when
# data/tiny_dofp is missing) — linear-only supervision (s0, s1, s2; s3 and saturated pixels
# masked) — and is scored on the clean Stokes EXRs of the test views (mono: the mean of
# R, G, B, what the sensor sees), where s3 counts as not observed.
base: tiny.yaml
name: tiny_dofp
data:
  root: data/tiny_dofp
  generate: configs/data/tiny_dofp.yaml
  image_key: raw_file_path   # train on the raw mosaics ...
  eval_image_key: file_path  # ... score against the clean Stokes
