# imCRBM study on a take that starts from standing (docs/RESULTS.md, the imCRBM study): the
# synthetic stand -> walk -> jog take of configs/stand_walk_run.yaml (phase-matched joins, 60 Hz),
# priors trained with standing clips in the data; 3 runs per row. The mixture priors (imCRBM-3L,
# labelled stand / walk / jog) with the paper's settings at three test temperatures and with the
# Baseline fallback; the CRBM and the Baseline as references (the 60 Hz training set is the most
# expensive of the study: one prior takes ~25 min on the shared 2 cores).
# Regenerate: fasttrack sweep configs/study_stand_walk_run.yaml --workers 2
name: study_stand_walk_run
output: ../runs/study_stand_walk_run
seed: 0

data:
  fps: 60
  blend: 8
  train:
    - {file: ../data/mocap/cmu/bvh/07_01.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_02.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_03.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_06.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_07.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_08.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_09.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_10.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_11.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/09_01.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_02.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_03.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_04.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_05.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_06.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_07.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_08.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_09.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_10.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/09_11.bvh, label: jog}
    - {file: ../data/mocap/cmu/bvh/02_02.bvh, label: walk}
    - {file: ../data/mocap/cmu/bvh/07_01.bvh, label: stand, start: 0, stop: 60, hold: 3.0, seed: 1, name: 07_01_stand}
    - {file: ../data/mocap/cmu/bvh/07_06.bvh, label: stand, start: 0, stop: 60, hold: 3.0, seed: 2, name: 07_06_stand}
    - {file: ../data/mocap/cmu/bvh/02_02.bvh, label: stand, start: 0, stop: 60, hold: 3.0, seed: 3, name: 02_02_stand}
  test:
    - {file: ../data/mocap/cmu/bvh/02_01.bvh, label: walk}
  join:
    - name: stand_walk_jog_02
      method: phase
      blend_seconds: 1.0
      parts:
        - {file: ../data/mocap/cmu/bvh/02_01.bvh, label: stand, start: 0, stop: 25, hold: 2.5, seed: 0}
        - {file: ../data/mocap/cmu/bvh/02_01.bvh, label: walk}
        - {file: ../data/mocap/cmu/bvh/02_03.bvh, label: jog}

model:
  precision: float32     # the default (older tables used float64)
  hidden: 100
  order: 1
  epochs: 500

studio:
  rig: quad
  fps: 60
  seed: 7

tracker:
  particles: 1000

evaluation:
  runs: 3

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  - {name: l3, dynamics: model, model: {components: 3, labelled: true}}
  - {name: l3_tau10, dynamics: model, model: {components: 3, labelled: true}, tau: 10.0}
  - {name: l3_tau100, dynamics: model, model: {components: 3, labelled: true}, tau: 100.0}
  - {name: l3_fallback, dynamics: model, model: {components: 3, labelled: true}, fallback: 0.1}
  # departure: tau chosen on the training data (the runner-up component drawn with probability 0.01
  # at the median training history; fasttrack.models.energy.share_temperature)
  - {name: l3_share, dynamics: model, model: {components: 3, labelled: true}, tau_share: 0.01}
  # beyond the paper: each component's statistics over its own share of the batch (the stand
  # component has 534 of the 2,985 training windows)
  - {name: l3_own, dynamics: model, model: {components: 3, labelled: true, component_norm: own}}
  - {name: l3_own_t100, dynamics: model, model: {components: 3, labelled: true, component_norm: own}, tau: 100.0}
