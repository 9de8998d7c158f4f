# Issue: multi-view walking, prior trained on the TEST subject (paper Table 1, "S5" column analog).
# First-order CRBM and unsupervised 10-component imCRBM trained on eight other walks of subject 07
# (07_02, 07_03, 07_06..07_11); held-out walk 07_01 (first 100 frames at 60 Hz), 4 cameras,
# 1000 particles, Baseline alongside, 10 runs each.
name: walk_same_subject
output: ../runs/walk_same_subject
seed: 0

data:
  fps: 60
  train:
    - {file: ../data/mocap/cmu/bvh/07_02.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_03.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_06.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_07.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_08.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_09.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_10.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_11.bvh, label: walk}
  test:
    - {file: ../data/mocap/cmu/bvh/07_01.bvh, label: walk, stop: 102}

model:
  precision: float64     # prediction dtype the tables of docs/RESULTS.md were made with (default float32)
  hidden: 100
  order: 1
  epochs: 500

studio:
  rig: quad
  fps: 60
  seed: 1

tracker:
  particles: 1000

evaluation:
  runs: 10

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  # the same CRBM trained for the paper's 5000 epochs (every other prior here: 500)
  - {name: crbm_e5000, dynamics: model, model: {epochs: 5000}}
  # imCRBM-10U: the statistics of a mini-batch are shared among 10 components, so each component learns at
  # about lr/10 with the paper's rate: 10x the paper's rates (lr 1e-2, lr_A 1e-4), 500 epochs, tracked at the
  # learning temperature tau = 100 (at tau = 1 its predictive spread collapses; docs/RESULTS.md section 5)
  - {name: imcrbm10u, dynamics: model, model: {components: 10, epochs: 500, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
