# imCRBM study, the paper's 5000 epochs (docs/RESULTS.md, the imCRBM study): the imCRBM-2L of the
# screen (configs/study_screen_35.yaml, the same take and training data) trained with Taylor's full
# recipe at its 5000 epochs (~45 min on the shared 2 cores), tracked at tau_test 1 and 100; 3 runs per row.
# Regenerate: fasttrack sweep configs/study_epochs_35.yaml --workers 2
name: study_epochs_35
output: ../runs/study_epochs_35
seed: 0

data:
  fps: 30
  blend: 4
  train:
    - {file: ../data/mocap/cmu/amc/35/30fps/35_01.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_02.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_03.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_04.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_05.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_06.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_07.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_08.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_09.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_10.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_11.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_12.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_13.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_14.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_15.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_16.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_17.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_19.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_20.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_21.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_22.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_23.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_24.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_25.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
    - {file: ../data/mocap/cmu/amc/35/30fps/35_26.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}
  test:
    - {file: ../data/mocap/cmu/amc/35/30fps/35_29.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk, start: 60, stop: 105}
  join:
    - name: walk_to_jog_35
      parts:
        - {file: ../data/mocap/cmu/amc/35/30fps/35_29.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk, start: 60, stop: 105}
        - {file: ../data/mocap/cmu/amc/35/30fps/35_18.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog, start: 8, stop: 36}

model:
  precision: float32     # the default (the published transition_35 table used float64)
  hidden: 100
  order: 1
  epochs: 500

studio:
  rig: quad
  fps: 30
  seed: 3

tracker:
  particles: 1000
  diffusion: {position: 30.0, angle: 0.1}

evaluation:
  runs: 3

methods:
  - {name: l2_taylor5000, dynamics: model, model: {components: 2, labelled: true, recipe: taylor, epochs: 5000}, gibbs_steps: 30}
  - {name: l2_taylor5000_t100, dynamics: model, model: {components: 2, labelled: true, recipe: taylor, epochs: 5000}, gibbs_steps: 30, tau: 100.0}
