# Issue: boxing-like motion with model order (paper Table 3 analog). CMU 02_05 (punch/strike, subject 02,
# in place) at 60 Hz, split into disjoint parts: frames 0-700 train the priors, frames 760-880 are the
# held-out test (120 tracked frames). First-order, third-order and sixth-order CRBMs vs the Baseline;
# 4 cameras, 200 particles (the paper's Table 3 setting), 5 runs each.
name: boxing_order
output: ../runs/boxing_order
seed: 0

data:
  fps: 60
  train:
    - {file: ../data/mocap/cmu/bvh/02_05.bvh, label: box, start: 0, stop: 700}
  test:
    - {file: ../data/mocap/cmu/bvh/02_05.bvh, label: box, start: 760, stop: 880}

model:
  precision: float64     # prediction dtype the tables of docs/RESULTS.md were made with (default float32)
  hidden: 100
  order: 1
  epochs: 500

studio:
  rig: quad
  fps: 60
  seed: 2

tracker:
  particles: 200

evaluation:
  runs: 5

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm1, dynamics: model, model: {order: 1}}
  - {name: crbm3, dynamics: model, model: {order: 3}}
  - {name: crbm6, dynamics: model, model: {order: 6}}
