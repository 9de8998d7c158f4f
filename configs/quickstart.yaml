# The README's main job: a few seconds of CMU walking, 4 cameras, Baseline vs a first-order CRBM.
# Trains a small CRBM on subject 07's other walks, renders held-out walk 07_01 in the studio,
# tracks it with both methods over 2 runs and writes report.md, plots and overlay videos.
name: quickstart
output: ../runs/quickstart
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
  frames: 180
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
