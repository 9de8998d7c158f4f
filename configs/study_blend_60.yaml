# imCRBM study at 60 Hz (docs/RESULTS.md section 8): the phase-matched walk -> jog of
# configs/transition_60_blend.yaml (subject 02, 1 s blend, root speed ramped), priors as
# configs/transition_60.yaml; the base imCRBM-2L at tau_test 1 and 100, the two ingredients that
# helped at 30 Hz (history noise, the Baseline share), the imCRBM-10U of section 5; 3 runs per row.
# Regenerate: fasttrack sweep configs/study_blend_60.yaml --workers 2
name: study_blend_60
output: ../runs/study_blend_60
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
    - {file: ../data/mocap/cmu/bvh/02_01.bvh, label: walk}
  test:
    - {file: ../data/mocap/cmu/bvh/02_02.bvh, label: walk, start: 40, stop: 100}
  join:
    - name: walk_to_jog_02_blend
      method: phase
      blend_seconds: 1.0
      parts:
        - {file: ../data/mocap/cmu/bvh/02_02.bvh, label: walk}
        - {file: ../data/mocap/cmu/bvh/02_03.bvh, label: jog}

model:
  precision: float32     # the default (older tables used float64)
  hidden: 100
  order: 1
  epochs: 500

studio:
  rig: quad
  fps: 60
  seed: 5

tracker:
  particles: 1000

evaluation:
  runs: 3

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  - {name: l2, dynamics: model, model: {components: 2, labelled: true}}
  - {name: l2_tau100, dynamics: model, model: {components: 2, labelled: true}, tau: 100.0}
  # departure: tau chosen on the training data (the runner-up component drawn with probability 0.01
  # at the median training history; fasttrack.models.energy.share_temperature)
  - {name: l2_share, dynamics: model, model: {components: 2, labelled: true}, tau_share: 0.01}
  - {name: l2_noise_t100, dynamics: model, model: {components: 2, labelled: true, history_noise: 1.0}, tau: 100.0}
  - {name: l2_fallback_t100, dynamics: model, model: {components: 2, labelled: true}, fallback: 0.1, tau: 100.0}
  - {name: u10_s5, dynamics: model, model: {components: 10, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
