name: spectral_tiny
description: >-
  Spectral test preset, renders in seconds: the tiny scene (a gold and a red sphere in the
  polarizing dome) in 3 bands of 10 nm (500, 550, 600 nm), 16x16, 6 train / 1 val / 2 test
  views.
# The sky's spectrum falls towards the red, the red plastic's reflectance rises, and gold's
# complex IOR (Mitsuba's Au table) makes its Fresnel polarization change with the wavelength.
render:
  width: 16
  height: 16
  spp: 32
  max_depth: 4
  seed: 0
  variant: auto
  fov_deg: 40
  spectral: {bands_nm: [500, 550, 600], bandwidth_nm: 10}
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
  red_plastic:
    type: pplastic
    alpha: 0.06
    diffuse_reflectance: {wavelengths_nm: [450, 540, 580, 650], values: [0.08, 0.1, 0.6, 0.7]}
  gold: {type: conductor, material: Au}
  floor: {type: diffuse, reflectance: 0.45}
  sky_polarizer: {type: polarizer, theta_deg: 0}
emitters:
  - {type: constant, radiance: {wavelengths_nm: [400, 500, 600, 700], values: [2.4, 1.9, 1.3, 1.0]}}
objects:
  - {name: red_ball, shape: sphere, center: [0.0, 0.7, 1.0], radius: 0.55, material: red_plastic}
  - {name: gold_ball, shape: sphere, center: [0.0, -0.7, 1.0], radius: 0.55, material: gold}
  - {name: floor, shape: rectangle, center: [0, 0, 0], size: [4, 4], material: floor}
  - {name: dome, shape: sphere, radius: 40, material: sky_polarizer, background: true}
scene_bbox: [[-2.0, -2.0, -0.05], [2.0, 2.0, 1.6]]
