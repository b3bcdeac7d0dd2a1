name: capture_textured
description: >-
  The capture benchmark scene (raw DoFP frames → Stokes → SfM poses → a trained field): a
  floor, a box and spheres covered with generated noise textures, a gold sphere, in the
  polarizing dome, seen by a mono IMX250MZR sensor (shot and read noise, 12 bits), 256x256,
  24 train / 6 val / 3 test views on two full orbits; structure-from-motion registers every
  view, the held-out ones included.
# Feature matching needs distinctive, non-repeating detail: every textured surface shows a
# generated fractal-noise bitmap (data_gen/textures.py) with its own seed; a checkerboard's
# identical corners would confuse it. The train rings are 22.5 and 45 degrees apart in
# azimuth (the upper ring above every other view of the lower one); val and test views lie
# between them (48 degrees elevation, azimuths off the rings' ones), so SfM registers them
# from the same folder of raw frames as the training views. The test views sit on the lower
# train ring but look across the horizon (18 degrees down, against the ring's 40: the top 15 %
# of each image lies above it), so the world xy-plane, where the Duff frame flips, crosses
# them in the levelled world (the capture bench's seam measurement) while SfM sees nearly the
# training views' viewpoints (held-out views at 8 or 15 degrees elevation were registered 60-120
# degrees off). 4 spp (test views 8): the sensor's shot noise is of the same order, and the 33
# views render in a few
# minutes with the scalar variant.
render:
  width: 256
  height: 256
  spp: 4
  max_depth: 4
  seed: 0
  variant: auto
  fov_deg: 50
cameras:
  target: [0, 0, 0.2]
  up: [0, 0, 1]
  radius: 3.5
  groups:
    - {split: train, placement: orbit, count: 16, elevation_deg: 40, azimuth_offset_deg: 0}
    - {split: train, placement: orbit, count: 8, elevation_deg: 55, azimuth_offset_deg: 22.5}
    - {split: val, placement: orbit, azimuths_deg: [10, 60, 100, 190, 240, 280],
       elevation_deg: 48}
    # on the lower train ring (eye 2.45 high, 2.68 from the axis), looking 18 degrees down
    - {split: test, placement: orbit, azimuths_deg: [55, 115, 175], elevation_deg: 18,
       radius: 2.82, target: [0, 0, 1.58], spp: 8}
materials:
  floor:
    type: diffuse
    reflectance:
      type: bitmap
      noise: {resolution: 1024, seed: 1, octaves: 5, cells: 12, persistence: 0.9, contrast: 0.7}
  crate:
    type: diffuse
    reflectance:
      type: bitmap
      noise: {resolution: 256, seed: 2, octaves: 4, cells: 6, persistence: 0.9, contrast: 0.7}
  red_plastic:
    type: pplastic
    alpha: 0.08
    diffuse_reflectance:
      type: bitmap
      noise: {resolution: 512, seed: 3, octaves: 4, cells: 8, mean: 0.4, contrast: 0.6,
              saturation: 0.8}
  blue_plastic:
    type: plastic
    diffuse_reflectance:
      type: bitmap
      noise: {resolution: 512, seed: 4, octaves: 4, cells: 8, mean: 0.35, contrast: 0.6,
              saturation: 0.8}
  gold: {type: conductor, material: Au}
  sky_polarizer: {type: polarizer, theta_deg: 0}
emitters:
  - {type: constant, radiance: 1.5}
objects:
  - {name: floor, shape: rectangle, center: [0, 0, 0], size: [6, 6], material: floor}
  - {name: crate, shape: box, center: [-0.6, 0.5, 0.35], size: [0.7, 0.7, 0.7],
     euler_xyz_deg: [0, 0, 20], material: crate}
  - {name: red_ball, shape: sphere, center: [0.6, 0.6, 0.45], radius: 0.45, material: red_plastic}
  - {name: blue_ball, shape: sphere, center: [-0.5, -0.6, 0.3], radius: 0.3,
     material: blue_plastic}
  - {name: gold_ball, shape: sphere, center: [0.4, -0.6, 0.4], radius: 0.4, material: gold}
  - {name: dome, shape: sphere, radius: 40, material: sky_polarizer, background: true}
# Content box for the radiance field (floor + objects; the dome is background).
scene_bbox: [[-3.0, -3.0, -0.05], [3.0, 3.0, 1.0]]
# The camera model (data_gen/capture.py, docs/cameras.md): a mono IMX250MZR with IMX250-like
# noise and a 12-bit ADC.
capture: {kind: dofp, sensor: IMX250MZR, exposure: 1.2, full_well: 10500, read_noise: 2.3,
          bits: 12, seed: 0}
