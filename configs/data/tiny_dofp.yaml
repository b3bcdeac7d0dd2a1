name: tiny_dofp
description: >-
  Test preset of the simulated polarization camera, renders in seconds: the tiny scene
  (two spheres in the polarizing dome, 24x24, 6 train / 1 val / 2 test views) captured by a
  mono DoFP sensor (IMX250MZR raw mosaics next to the clean Stokes EXRs).
render:
  width: 24
  height: 24
  spp: 16
  max_depth: 4
  seed: 0
  variant: auto
  fov_deg: 40
cameras:
  target: [0, 0, 1]
  up: [0, 0, 1]
  radius: 4.0
  groups:
    - {split: train, placement: orbit, count: 4, elevation_deg: 0, azimuth_offset_deg: 15}
    - {split: train, placement: orbit, count: 2, elevation_deg: 15, azimuth_offset_deg: 60}
    - {split: val, placement: orbit, azimuths_deg: [50], elevation_deg: 0}
    - {split: test, placement: orbit, azimuths_deg: [30, 225], elevation_deg: 0}
materials:
  red_plastic: {type: pplastic, diffuse_reflectance: [0.7, 0.12, 0.08], alpha: 0.06}
  gold: {type: conductor, material: Au}
  floor: {type: diffuse, reflectance: 0.45}
  sky_polarizer: {type: polarizer, theta_deg: 0}
emitters:
  - {type: constant, radiance: 1.5}
objects:
  - {name: red_ball, shape: sphere, center: [0.0, 0.7, 1.0], radius: 0.55, material: red_plastic}
  - {name: gold_ball, shape: sphere, center: [0.0, -0.7, 1.0], radius: 0.55, material: gold}
  - {name: floor, shape: rectangle, center: [0, 0, 0], size: [4, 4], material: floor}
  - {name: dome, shape: sphere, radius: 40, material: sky_polarizer, background: true}
scene_bbox: [[-2.0, -2.0, -0.05], [2.0, 2.0, 1.6]]
# The camera model (data_gen/capture.py, docs/cameras.md): a mono IMX250MZR with IMX250-like
# noise, exposed so that the brightest raw pixels (~0.1 %: polarizer cells aligned with
# the sky's polarization, s0 ~ 0.75, DoP ~ 1) saturate: their Stokes pixels are masked.
capture: {kind: dofp, sensor: IMX250MZR, exposure: 1.2, full_well: 10500, read_noise: 2.3,
          bits: 12, seed: 0}
