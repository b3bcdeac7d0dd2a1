name: gallery
description: >-
  Richer scene: plastic, gold, rough aluminium, glass, rough copper torus, diffuse box and
  cylinder under an area light; upper-hemisphere cameras (64x64, 48 train / 4 val / 8 test).
render:
  width: 64
  height: 64
  spp: 128
  max_depth: 8
  seed: 1
  variant: auto
  fov_deg: 40
cameras:
  target: [0, 0, 0.6]
  up: [0, 0, 1]
  radius: 4.5
  groups:
    - {split: train, placement: upper_hemisphere, count: 48, min_elevation_deg: 5,
       max_elevation_deg: 70}
    - {split: val, placement: upper_hemisphere, count: 4, min_elevation_deg: 10,
       max_elevation_deg: 60}
    - {split: test, placement: orbit, azimuths_deg: [20, 65, 110, 160, 205, 250, 295, 340],
       elevation_deg: 20}
materials:
  red_plastic: {type: pplastic, diffuse_reflectance: [0.75, 0.1, 0.08], alpha: 0.08}
  green_plastic: {type: plastic, diffuse_reflectance: [0.1, 0.5, 0.15]}
  gold: {type: conductor, material: Au}
  rough_aluminium: {type: roughconductor, material: Al, alpha: 0.15}
  rough_copper: {type: roughconductor, material: Cu, alpha: 0.25}
  glass: {type: dielectric, int_ior: 1.5}
  white: {type: diffuse, reflectance: [0.7, 0.7, 0.65]}
  floor: {type: diffuse, reflectance: [0.35, 0.33, 0.3]}
  lamp: {type: diffuse, reflectance: 0.0}
emitters:
  - {type: constant, radiance: 0.6}
objects:
  - {name: plastic_ball, shape: sphere, center: [0.9, 0.9, 0.5], radius: 0.5,
     material: red_plastic}
  - {name: gold_ball, shape: sphere, center: [-0.9, 0.9, 0.45], radius: 0.45, material: gold}
  - {name: glass_ball, shape: sphere, center: [0.0, 0.0, 0.55], radius: 0.55, material: glass}
  - {name: aluminium_ball, shape: sphere, center: [-0.9, -0.9, 0.5], radius: 0.5,
     material: rough_aluminium}
  - {name: copper_torus, shape: torus, center: [0.95, -0.9, 0.25], major_radius: 0.45,
     minor_radius: 0.18, euler_xyz_deg: [0, 0, 20], material: rough_copper}
  - {name: box, shape: box, center: [0.0, 1.45, 0.3], size: [0.6, 0.6, 0.6],
     euler_xyz_deg: [0, 0, 35], material: white}
  - {name: column, shape: cylinder, center: [0.0, -1.5, 0.6], radius: 0.22, length: 1.2,
     material: green_plastic}
  - {name: column_cap, shape: disk, center: [0.0, -1.5, 1.2], radius: 0.22,
     material: green_plastic}
  - {name: floor, shape: rectangle, center: [0, 0, 0], size: [5, 5], material: floor}
  - {name: lamp, shape: rectangle, center: [1.5, 1.0, 4.0], size: [1.5, 1.5],
     euler_xyz_deg: [200, 20, 0], material: lamp, emitter: {radiance: 10.0}, background: true}
scene_bbox: [[-2.5, -2.5, -0.05], [2.5, 2.5, 1.3]]
