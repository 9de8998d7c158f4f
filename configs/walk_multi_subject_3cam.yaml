# Issue: multi-view walking with 3 cameras (paper Table 2 analog: HumanEva-I walking, subjects tracked
# with a prior trained on the pooled subjects). Same priors as walk_multi_subject (02 + 07 + 35 walks);
# tested on subject 02's held-out walk 02_02 (first 100 frames at 60 Hz) with cameras BW1..BW3 only,
# 1000 particles, Baseline alongside, 10 runs each.
name: walk_multi_subject_3cam
output: ../runs/walk_multi_subject_3cam
seed: 0

data:
  fps: 60
  train:
    - {file: ../data/mocap/cmu/bvh/02_01.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_02.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_03.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_06.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_07.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_08.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_09.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_10.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_11.bvh, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_01.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_02.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_03.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_04.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_05.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_06.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_07.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_08.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
  test:
    - {file: ../data/mocap/cmu/bvh/02_02.bvh, label: walk, stop: 102}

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
  cameras: [BW1, BW2, BW3]

evaluation:
  runs: 10

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  # imCRBM-10U: the statistics of a mini-batch are shared among 10 components, so each component learns at
  # about lr/10 with the paper's rate: 10x the paper's rates (lr 1e-2, lr_A 1e-4), 500 epochs, tracked at the
  # learning temperature tau = 100 (at tau = 1 its predictive spread collapses; docs/RESULTS.md section 5)
  - {name: imcrbm10u, dynamics: model, model: {components: 10, epochs: 500, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
  # the imCRBM study (docs/RESULTS.md section 8): Taylor's recipe on the 3-view walk, at 500 and 5000 epochs
  - {name: u10_taylor, dynamics: model, model: {components: 10, recipe: taylor, epochs: 500}, gibbs_steps: 30}
  - {name: u10_taylor_t100, dynamics: model, model: {components: 10, recipe: taylor, epochs: 500}, gibbs_steps: 30, tau: 100.0}
  - {name: u10_taylor5000_t100, dynamics: model, model: {components: 10, recipe: taylor, epochs: 5000}, gibbs_steps: 30, tau: 100.0}
