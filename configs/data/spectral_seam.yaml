name: spectral_seam
description: >-
  Spectral seam scene (docs/spectral.md): the singularity geometry (four spheres at camera
  height in a horizontally polarizing dome) with wavelength-dependent spectra, 21 bands of
  10 nm from 450 to 650 nm, 32x32, 36 train views at 256 spp, 4 test views at 1024 spp.
# Derived from configs/data/singularity.yaml at a quarter of its pixels (the evidence run
# renders and trains on 2 CPU cores in minutes). The Duff seam is the image row pair 15|16 of
# the 0-degree views; the horizontal test views look along 45 + k 90 degrees (where the Duff
# frame's turn across the plane is a sign flip). Polarization varies with the wavelength:
# the sky (the dome under a bluish emitter) is DoP 1 with a falling spectrum; gold and copper
# reflect it with their spectral complex IORs (Mitsuba's tables), so their DoP, AoLP and s3
# change across the bands; the plastics add diffuse light (unpolarized) whose spectrum rises
# (red) or falls (blue), so their DoP changes the other way. The warm lamp adds unpolarized
# highlights. 21 bands in one pass: each pixel sample draws 4 wavelengths, so each band gets
# about 256 * 4 / 21 = 49 wavelength samples per training pixel (195 per test pixel).
render:
  width: 32
  height: 32
  spp: 256
  max_depth: 8
  seed: 0
  variant: auto
  fov_deg: 40
  spectral:
    bands_nm: [450, 460, 470, 480, 490, 500, 510, 520, 530, 540, 550, 560, 570, 580, 590,
               600, 610, 620, 630, 640, 650]
    bandwidth_nm: 10
cameras:
  target: [0, 0, 1]
  up: [0, 0, 1]
  radius: 4.0
  groups:
    - {split: train, placement: orbit, count: 24, elevation_deg: 0, azimuth_offset_deg: 0}
    - {split: train, placement: orbit, count: 6, elevation_deg: 15, azimuth_offset_deg: 30}
    - {split: train, placement: orbit, count: 6, elevation_deg: -8, azimuth_offset_deg: 0}
    - {split: val, placement: orbit, azimuths_deg: [50], elevation_deg: 0, spp: 512}
    - {split: test, placement: orbit, azimuths_deg: [45, 135, 225, 315], elevation_deg: 0,
       spp: 1024}
world_pose:
  euler_xyz_deg: [0, 0, 0]
materials:
  red_plastic:
    type: pplastic
    alpha: 0.06
    diffuse_reflectance: {wavelengths_nm: [450, 550, 590, 650], values: [0.06, 0.08, 0.55, 0.7]}
  blue_plastic:
    type: pplastic
    alpha: 0.15
    diffuse_reflectance: {wavelengths_nm: [450, 500, 560, 650], values: [0.65, 0.5, 0.12, 0.08]}
  gold: {type: conductor, material: Au}
  rough_copper: {type: roughconductor, material: Cu, alpha: 0.2}
  floor: {type: diffuse, reflectance: 0.45}
  sky_polarizer: {type: polarizer, theta_deg: 0}
  lamp: {type: diffuse, reflectance: 0.0}
emitters:
  - {type: constant, radiance: {wavelengths_nm: [400, 500, 600, 700], values: [2.2, 1.7, 1.25, 1.0]}}
objects:
  - {name: red_ball, shape: sphere, center: [0.7, 0.7, 1.0], radius: 0.55, material: red_plastic}
  - {name: gold_ball, shape: sphere, center: [-0.7, 0.7, 1.0], radius: 0.55, material: gold}
  - {name: blue_ball, shape: sphere, center: [-0.7, -0.7, 1.0], radius: 0.55,
     material: blue_plastic}
  - {name: copper_ball, shape: sphere, center: [0.7, -0.7, 1.0], radius: 0.55,
     material: rough_copper}
  - {name: floor, shape: rectangle, center: [0, 0, 0], size: [5, 5], material: floor}
  - {name: dome, shape: sphere, center: [0, 0, 0], radius: 40, material: sky_polarizer,
     background: true}
  - {name: lamp, shape: rectangle, center: [0, 0, 4.5], size: [1.5, 1.5],
     euler_xyz_deg: [180, 0, 0], material: lamp, background: true,
     emitter: {radiance: {wavelengths_nm: [400, 550, 700], values: [4.0, 8.0, 12.0]}}}
scene_bbox: [[-2.5, -2.5, -0.05], [2.5, 2.5, 1.75]]
