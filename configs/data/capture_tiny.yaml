name: capture_tiny
description: >-
  Test preset of the capture path (raw DoFP frames → Stokes → SfM poses): a floor, boxes and
  spheres covered with generated noise textures in the polarizing dome, seen by a mono
  IMX250MZR sensor, 128x128, 12 train / 1 val / 1 test views on two overlapping orbits;
  renders in seconds and structure-from-motion registers every view.
# Feature matching needs distinctive, non-repeating detail: every textured surface shows a
# generated fractal-noise bitmap (data_gen/textures.py) with its own seed. The orbits are
# 30 degrees apart in azimuth, the second ring staggered by 15 degrees: neighbouring views
# share most of the floor.
render:
  width: 128
  height: 128
  spp: 8
  max_depth: 4
  seed: 0
  variant: auto
  fov_deg: 50
cameras:
  target: [0, 0, 0.2]
  up: [0, 0, 1]
  radius: 3.5
  groups:
    - {split: train, placement: orbit, azimuths_deg: [0, 30, 60, 90, 120, 150], elevation_deg: 40}
    - {split: train, placement: orbit, azimuths_deg: [15, 45, 75, 105, 135, 165], elevation_deg: 55}
    - {split: val, placement: orbit, azimuths_deg: [50], elevation_deg: 48}
    - {split: test, placement: orbit, azimuths_deg: [100], elevation_deg: 48}
materials:
  floor:
    type: diffuse
    reflectance:
      type: bitmap
      noise: {resolution: 512, seed: 1, octaves: 4, cells: 12, persistence: 0.9, contrast: 0.7}
  crate:
    type: diffuse
    reflectance:
      type: bitmap
      noise: {resolution: 256, seed: 2, octaves: 3, cells: 6, persistence: 0.9, contrast: 0.7}
  red_plastic:
    type: pplastic
    alpha: 0.08
    diffuse_reflectance:
      type: bitmap
      noise: {resolution: 256, seed: 3, octaves: 4, cells: 4, mean: 0.4, contrast: 0.6,
              saturation: 0.8}
  gold: {type: conductor, material: Au}
  sky_polarizer: {type: polarizer, theta_deg: 0}
emitters:
  - {type: constant, radiance: 1.5}
objects:
  - {name: floor, shape: rectangle, center: [0, 0, 0], size: [5, 5], material: floor}
  - {name: crate, shape: box, center: [-0.6, 0.5, 0.35], size: [0.7, 0.7, 0.7],
     euler_xyz_deg: [0, 0, 20], material: crate}
  - {name: red_ball, shape: sphere, center: [0.6, 0.6, 0.45], radius: 0.45, material: red_plastic}
  - {name: gold_ball, shape: sphere, center: [0.1, -0.7, 0.4], radius: 0.4, material: gold}
  - {name: dome, shape: sphere, radius: 40, material: sky_polarizer, background: true}
scene_bbox: [[-2.5, -2.5, -0.05], [2.5, 2.5, 1.0]]
# The camera model (data_gen/capture.py, docs/cameras.md): a mono IMX250MZR with IMX250-like
# noise and a 12-bit ADC.
capture: {kind: dofp, sensor: IMX250MZR, exposure: 1.2, full_well: 10500, read_noise: 2.3,
          bits: 12, seed: 0}
