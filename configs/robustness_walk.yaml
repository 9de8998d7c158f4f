# Robustness study (docs/RESULTS.md §7): the quickstart's prior and walk 07_01 (first 102 frames), clean
# capture; tools/robustness.py runs it again with one studio.degrade field at each level, e.g.
#   python tools/robustness.py configs/robustness_walk.yaml calib_rotation_deg 0.5 1.5
# (level 0 is this config itself, in runs/robustness_walk/clean/) and plots the curves.
name: robustness_walk
output: ../runs/robustness_walk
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
    - {file: ../data/mocap/cmu/bvh/07_01.bvh, label: walk}

model:
  hidden: 100
  order: 1
  epochs: 500

studio:
  rig: quad
  fps: 60
  frames: 102
  seed: 0

observe:
  scale: 0.5

tracker:
  particles: 1000
  gibbs_steps: 100

evaluation:
  runs: 2

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
