# A miniature end-to-end run for the test suite and smoke checks: a few frames, few particles,
# a tiny CRBM, two cameras at quarter resolution.
name: tiny
output: ../runs/tiny
seed: 0

data:
  fps: 30
  train:
    - {file: ../data/mocap/cmu/amc/35/30fps/35_01.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_02.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
  test:
    - {file: ../data/mocap/cmu/amc/35/30fps/35_29.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}

model:
  hidden: 16
  epochs: 20
  cd_steps: 2

studio:
  rig: quad
  fps: 30
  frames: 8
  cameras: [BW1, BW2]
  image_size: [320, 240]

observe:
  scale: 0.5

tracker:
  particles: 64
  gibbs_steps: 10

evaluation:
  runs: 2

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
