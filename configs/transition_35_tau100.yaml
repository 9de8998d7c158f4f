# Diagnostic for transition_35 (same take, observations and priors): the imCRBM-2L tracked with the
# test-time component temperature equal to the learning temperature (tracker.tau: 100 instead of 1).
# At tau = 1 the component posterior of transition_35 never leaves "walk" and the track is lost at the
# join; this run asks whether a softer component draw lets the particles switch to "jog".
# Issue: tracking over an activity transition (paper Table 4 / Fig. 3 analog) at 30 Hz, CMU subject 35.
# Priors are trained on 16 walks (35_01..16) and 9 jogs (35_17, 35_19..26), none with a transition.
# No shipped take contains a walk->jog transition, so the test sequence is SYNTHETIC: held-out walk
# 35_29 (frames 60:105) joined to held-out jog 35_18 (frames 8:36) with an 4-frame slerp blend
# (fasttrack.motion.join; the take is flagged synthetic and carries the walk/jog segments).
# Baseline, CRBM, imCRBM-2L (2 components fixed by the training labels) and imCRBM-10U (10 components,
# unsupervised); 4 cameras, 1000 particles, 5 runs each. The Baseline's diffusion is doubled for 30 Hz.
name: transition_35_tau100
output: ../runs/transition_35_tau100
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
  tau: 100.0
  methods: [imcrbm2l]

evaluation:
  runs: 5

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  - {name: imcrbm2l, dynamics: model, model: {components: 2, labelled: true}}
  - {name: imcrbm10u, dynamics: model, model: {components: 10, epochs: 200}}
