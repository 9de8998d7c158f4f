# docs/RESULTS.md section 4, the root-height bias across subjects: a CRBM trained on subject 35's walks
# tracks subject 07's walk 07_01 (first 60 frames, 4 cameras, 1000 particles, 2 runs) with the
# prior's root height relative to the standing pelvis height (tracker.root_height: relative).
name: root_height_35_relative
output: ../runs/root_height_35_relative
seed: 0
data:
  fps: 60
  train:
    - {file: ../data/mocap/cmu/amc/35/30fps/35_01.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_02.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_03.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_04.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_05.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_06.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_07.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_08.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
  test:
    - {file: ../data/mocap/cmu/bvh/07_01.bvh, label: walk, stop: 102}
model: {precision: float64, hidden: 100, order: 1, epochs: 500}
studio: {rig: quad, fps: 60, seed: 1}
tracker: {particles: 1000, frames: 60, root_height: relative}
evaluation: {runs: 2}
methods:
  - {name: crbm, dynamics: model}
