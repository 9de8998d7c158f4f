# imCRBM study on real, unscripted transitions (docs/RESULTS.md, the imCRBM study): train on the
# mocap6 take 13_30 (five exercises, labelled per frame), track part of 13_31 (twist -> jog in place ->
# arm circles) as configs/multi_activity.yaml; 3 runs per row. 35.asf stands in for subject 13's ASF.
# Regenerate: fasttrack sweep configs/study_multi_activity.yaml --workers 2
name: study_multi_activity
output: ../runs/study_multi_activity
seed: 0

data:
  fps: 30
  train:
    - {file: ../data/mocap/cmu/mocap6/13_30.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: exercise, labels: ../data/mocap/cmu/mocap6/truelabels/13_30.txt}
  test:
    - {file: ../data/mocap/cmu/mocap6/13_31.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: exercise, start: 350, stop: 575, labels: ../data/mocap/cmu/mocap6/truelabels/13_31.txt}

model:
  precision: float32     # the default (older tables used float64)
  hidden: 100
  order: 1
  epochs: 500

studio:
  rig: quad
  fps: 30
  seed: 13

tracker:
  particles: 1000
  diffusion: {position: 30.0, angle: 0.1}

evaluation:
  runs: 3

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  - {name: crbm_taylor, dynamics: model, model: {recipe: taylor, epochs: 500}, gibbs_steps: 30}
  # imCRBM-5L: one component per exercise of the training take, at tau_test 1 and 100
  - {name: l5, dynamics: model, model: {components: 5, labelled: true}}
  - {name: l5_tau100, dynamics: model, model: {components: 5, labelled: true}, tau: 100.0}
  - {name: l5_taylor_t100, dynamics: model, model: {components: 5, labelled: true, recipe: taylor, epochs: 500}, gibbs_steps: 30, tau: 100.0}
  - {name: l5_lr10_t100, dynamics: model, model: {components: 5, labelled: true, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
  # departure: tau chosen on the training data (the runner-up component drawn with probability 0.01
  # at the median training history; fasttrack.models.energy.share_temperature)
  - {name: l5_share, dynamics: model, model: {components: 5, labelled: true}, tau_share: 0.01}
  - {name: l5_lr10_share, dynamics: model, model: {components: 5, labelled: true, lr: 1.0e-2, lr_A: 1.0e-4}, tau_share: 0.01}
  # imCRBM-10U: the settings of docs/RESULTS.md section 5 and Taylor's recipe at 500 epochs
  - {name: u10_s5, dynamics: model, model: {components: 10, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
  - {name: u10_taylor_t100, dynamics: model, model: {components: 10, recipe: taylor, epochs: 500}, gibbs_steps: 30, tau: 100.0}
