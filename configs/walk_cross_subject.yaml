# Issue: multi-view walking across subjects (paper Table 1 analog). A first-order CRBM trained on
# OTHER subjects' walks (CMU 02 and 35) tracks held-out subject 07 walk 07_01 (first 150 frames at
# 60 Hz) in 4 cameras with 1000 particles; the Baseline sees the same observations. 5 runs each.
name: walk_cross_subject
output: ../runs/walk_cross_subject
seed: 0

data:
  fps: 60
  train:
    - {file: ../data/mocap/cmu/bvh/02_01.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/02_02.bvh, label: walk}
    - {file: ../data/mocap/cmu/amc/35/120fps/35_01.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_02.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_03.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_04.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_05.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_06.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_07.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_08.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
  test:
    - {file: ../data/mocap/cmu/bvh/07_01.bvh, label: walk, stop: 152}

model:
  precision: float64     # prediction dtype the tables of docs/RESULTS.md were made with (default float32)
  hidden: 100
  order: 1
  epochs: 1000

studio:
  rig: quad
  fps: 60
  seed: 1

tracker:
  particles: 1000

evaluation:
  runs: 5

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
