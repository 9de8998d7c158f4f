# Issue: monocular tracking (paper §6.3, Fig. 4 analog). Each camera of the quad rig alone
# (tracker.monocular: true) tracks held-out subject-07 walk 07_01 (first 100 frames at 60 Hz) with a
# first-order and a sixth-order CRBM trained on five other 07 walks, using the bidirectional
# silhouette term only (no edges). 1000 particles (as the paper), 10 runs per camera and model. A run is "lost" from
# the first of 10 consecutive frames with a 15-marker error above 200 mm (evaluation.lost_*).
name: monocular
output: ../runs/monocular
seed: 0

data:
  fps: 60
  train:
    - {file: ../data/mocap/cmu/bvh/07_02.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_03.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_06.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_07.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_08.bvh, label: walk}
  test:
    - {file: ../data/mocap/cmu/bvh/07_01.bvh, label: walk, stop: 100}

model:
  precision: float64     # prediction dtype the tables of docs/RESULTS.md were made with (default float32)
  hidden: 100
  order: 1
  epochs: 500

studio:
  rig: quad
  fps: 60
  seed: 4

likelihood:
  bidirectional: 1.0
  edge: 0.0

tracker:
  particles: 1000
  monocular: true

evaluation:
  runs: 10
  lost_mm: 200.0
  lost_frames: 10

methods:
  - {name: crbm1, dynamics: model, model: {order: 1}}
  - {name: crbm6, dynamics: model, model: {order: 6}}
