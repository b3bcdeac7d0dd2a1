# The seam demo at its pre-retune settings (demo_300s.yaml: 300 s per head, 1024 rays, 8
# position frequencies) on the 128x128 variant of its scene (configs/data/singularity128.yaml):
# 4x the pixels per view. docs/history.md's 128² measurements were made with these settings.
# nesp-s2l2 rf-demo --config configs/experiments/demo128.yaml --out runs/rf_demo128
base: demo_300s.yaml
name: demo128
data:
  root: data/singularity128
  generate: configs/data/singularity128.yaml
