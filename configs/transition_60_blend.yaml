# Issue 12: the 60 Hz walk -> jog transition of transition_60.yaml with a phase-matched blend instead of
# the 8-frame splice. Priors and methods exactly as in transition_60.yaml (same training data, so the
# priors' stamps are shared). The test sequence is SYNTHETIC: subject 02's held-out walk 02_02 (all 149
# frames at 60 Hz) joined to its held-out jog 02_03 (all 87 frames) the way motion graphs do
# (fasttrack.motion.join.phase_join_clips): foot contacts give the gait phase, the jog is cut where its
# phase matches the walk's, the blend is time-warped over one full cycle of the blended gait (1 s) and the
# root speed ramps smoothly from ~1.6 m/s to ~2.6 m/s. Flagged synthetic; walk/jog segments split mid-blend.
name: transition_60_blend
output: ../runs/transition_60_blend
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
  precision: float64     # prediction dtype the tables of docs/RESULTS.md were made with (default float32)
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
  runs: 10

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  - {name: imcrbm2l, dynamics: model, model: {components: 2, labelled: true}}
  # imCRBM-10U: 10x the paper's rates (each of 10 components gets ~1/10 of a mini-batch's statistics),
  # 500 epochs, tracked at the learning temperature tau = 100 (docs/RESULTS.md section 5)
  - {name: imcrbm10u, dynamics: model, model: {components: 10, epochs: 500, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
  # the same labelled prior, tracked at its learning temperature (per-method test-time tau)
  - {name: imcrbm2l_t100, dynamics: model, model: {components: 2, labelled: true}, tau: 100.0}
