# The real capture (wwbottle.yaml) with a learned position encoding: factorized planes
# (K-Planes' space planes) held smooth by their total variation. On this capture, at full
# resolution and 15 minutes per head, it scores +0.5 dB (S2L2) and +0.6 dB (Duff) over
# wwbottle.yaml's positional field (docs/real_capture.md, "Levers"). The data path is one
# argument:
#   nesp-train --config configs/experiments/wwbottle_planes.yaml data.root=<the wwbottle folder>
# Every setting that differs from wwbottle.yaml, and why:
base: wwbottle.yaml
name: wwbottle_planes
model:
  encoding: planes
  # Coarse levels only: finer ones (128, 256 nodes) memorize the training rays here (a texel
  # in front of one camera sees that camera's rays only); 8 features per plane and level
  plane_resolutions: [16, 32, 64]
  plane_features: 8
  depth: 1                 # the planes carry the position: a 1 x 64 trunk decodes them
sampler:
  # No samples within 3 units of a camera (the cameras sit 4.9-6.4 units from the origin):
  # without it the planes put screens in front of the cameras (-1.1 dB)
  near: 3.0
train:
  # K-Planes' total variation of the planes, strong: at 0.1 or less they memorize the
  # training rays (held-out 8.3-9.4 dB)
  plane_tv_weight: 1.0
