name: singularity
description: >-
  Default seam demo: four spheres at camera height inside a horizontally polarizing dome,
  cameras mostly at 0 deg elevation (64x64, 52 train and 2 val views at 64 spp, 6 test views
  at 256 spp, multi-jittered samples).
# Designed from the prototype (docs/radiance_field.md, "The prototype"): the Duff frame
# jumps where the propagation direction crosses the world xy-plane (d_z = 0). With the camera
# at the height of the sphere centres and 0 deg elevation, that is one fixed image row (31|32 at 64x64) through smooth sphere
# equators and a sky that is strongly (DoP ~ 1) polarized, so the jump is visible across
# the whole width. Crossing d_z = 0 the Duff frame turns (s1, s2) by -4 psi (psi the
# propagation azimuth): the four horizontal test views look along psi = 45 + k 90 deg, where
# that turn is a sign flip (the largest jump), never at multiples of 90 deg (no jump); they
# lie midway between training views of the 10-degree ring.
# Samples: Mitsuba's multijitter sampler (jittered strata). Measured on test view 0
# (docs/datagen.md, "Samplers"): s0 noise variance per pixel 1.8e-4 at 64 spp and 4.0e-5 at
# 256 spp, against 5.3e-4 and 6.3e-5 for independent samples at 128 and 1024 spp (the spp
# this preset used before). So the training views at 64 spp are 3x less noisy than before,
# the test views at 256 spp less noisy than at 1024 (the noise cap of the measured s0 PSNR
# 43.9 dB instead of 42.0 dB), and the dataset is 20.4 M samples instead of 54.5 M.
render:
  width: 64
  height: 64
  spp: 64
  sampler: multijitter
  max_depth: 8
  seed: 0
  variant: auto
  fov_deg: 40
cameras:
  target: [0, 0, 1]
  up: [0, 0, 1]
  radius: 4.0
  groups:
    - {split: train, placement: orbit, count: 36, elevation_deg: 0, azimuth_offset_deg: 0}
    - {split: train, placement: orbit, count: 8, elevation_deg: 15, azimuth_offset_deg: 22.5}
    - {split: train, placement: orbit, count: 8, elevation_deg: -8, azimuth_offset_deg: 0}
    - {split: val, placement: orbit, azimuths_deg: [50, 160], elevation_deg: 0}
    - {split: test, placement: orbit, azimuths_deg: [45, 135, 225, 315], elevation_deg: 0,
       spp: 256}
    - {split: test, placement: orbit, azimuths_deg: [60], elevation_deg: 10, spp: 256}
    - {split: test, placement: orbit, azimuths_deg: [250], elevation_deg: -5, spp: 256}
world_pose:
  euler_xyz_deg: [0, 0, 0]
materials:
  red_plastic: {type: pplastic, diffuse_reflectance: [0.7, 0.12, 0.08], alpha: 0.06}
  blue_plastic: {type: pplastic, diffuse_reflectance: [0.1, 0.2, 0.65], alpha: 0.15}
  gold: {type: conductor, material: Au}
  rough_copper: {type: roughconductor, material: Cu, alpha: 0.2}
  floor: {type: diffuse, reflectance: [0.45, 0.45, 0.42]}
  sky_polarizer: {type: polarizer, theta_deg: 0}
  lamp: {type: diffuse, reflectance: 0.0}
emitters:
  - {type: constant, radiance: 1.5}
objects:
  - {name: red_ball, shape: sphere, center: [0.7, 0.7, 1.0], radius: 0.55, material: red_plastic}
  - {name: gold_ball, shape: sphere, center: [-0.7, 0.7, 1.0], radius: 0.55, material: gold}
  - {name: blue_ball, shape: sphere, center: [-0.7, -0.7, 1.0], radius: 0.55,
     material: blue_plastic}
  - {name: copper_ball, shape: sphere, center: [0.7, -0.7, 1.0], radius: 0.55,
     material: rough_copper}
  - {name: floor, shape: rectangle, center: [0, 0, 0], size: [5, 5], material: floor}
  # The dome polarizes the light of the environment along its horizontal tangent e_phi
  # (theta_deg 0), so the whole sky and every reflection of it carry strong polarization.
  - {name: dome, shape: sphere, center: [0, 0, 0], radius: 40, material: sky_polarizer,
     background: true}
  # The lamp: 3 x 3 at radiance 2 (the power of the earlier 1.5 x 1.5 at radiance 8). Its
  # mirror images in the gold and copper spheres were glints of s0 up to 8 on < 1 % of the test
  # pixels that carried 56-70 % of S2L2's squared s0 error, 32-64 % of Duff's (docs/history.md); 4x the
  # area at 1/4 the radiance keeps the lighting and the polarization, not the outliers.
  - {name: lamp, shape: rectangle, center: [0, 0, 4.5], size: [3.0, 3.0],
     euler_xyz_deg: [180, 0, 0], material: lamp, emitter: {radiance: 2.0}, background: true}
# Content box for the radiance field (spheres + floor; the dome and lamp are background).
scene_bbox: [[-2.5, -2.5, -0.05], [2.5, 2.5, 1.75]]
