# The quickstart job on HumanEva-like capture conditions (studio.conditions: humaneva; docs/RESULTS.md §7):
# grey 640x480 at 60 Hz, noise, flicker, a lighting change between plates and take, motion blur,
# MJPG at quality 75 and a lab's calibration error. Same training, take, tracker; 3 runs.
name: quickstart_humaneva
output: ../runs/quickstart_humaneva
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
  conditions: humaneva

observe:
  scale: 0.5

tracker:
  particles: 1000
  gibbs_steps: 100

evaluation:
  runs: 3

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
