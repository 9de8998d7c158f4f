# Issue 12: the 30 Hz walk -> jog transition of transition_35.yaml with a phase-matched blend instead of
# the 4-frame splice. Priors and methods exactly as in transition_35.yaml (same training data, so the
# priors' stamps are shared). The test sequence is SYNTHETIC: held-out walk 35_29 (frames 45:125) joined
# to held-out jog 35_18 (all 44 frames) the way motion graphs do (fasttrack.motion.join.phase_join_clips):
# foot contacts give both clips' gait phase, the jog is cut where its phase matches the walk's, the blend
# is time-warped over one full cycle of the blended gait (>= 1 s) and the root speed ramps smoothly from
# the walk's ~1.1 m/s to the jog's ~3.1 m/s. Flagged synthetic; walk/jog segments split mid-blend.
name: transition_35_blend
output: ../runs/transition_35_blend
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
    - name: walk_to_jog_35_blend
      method: phase
      blend_seconds: 1.0
      parts:
        - {file: ../data/mocap/cmu/amc/35/30fps/35_29.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: walk, start: 45, stop: 125}
        - {file: ../data/mocap/cmu/amc/35/30fps/35_18.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: jog}

model:
  precision: float64     # prediction dtype the tables of docs/RESULTS.md were made with (default float32)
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
