# imCRBM study, the realistic 30 Hz walk -> jog (docs/RESULTS.md, the imCRBM study): the take of
# configs/transition_35_blend.yaml (phase-matched, 1 s blend, speed ramped) with the informative methods of
# the screen (configs/study_screen_35.yaml: the same training data, so the same priors); 3 runs per row.
# Regenerate: fasttrack sweep configs/study_blend_35.yaml --workers 2
name: study_blend_35
output: ../runs/study_blend_35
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
  precision: float32     # the default (older tables used float64)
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
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  - {name: crbm_taylor, dynamics: model, model: {recipe: taylor, epochs: 500}, gibbs_steps: 30}
  - {name: l2, dynamics: model, model: {components: 2, labelled: true}}
  - {name: l2_tau100, dynamics: model, model: {components: 2, labelled: true}, tau: 100.0}
  # departure: tau chosen on the training data (the runner-up component drawn with probability 0.01
  # at the median training history; fasttrack.models.energy.share_temperature)
  - {name: l2_share, dynamics: model, model: {components: 2, labelled: true}, tau_share: 0.01}
  # departure: each component's statistics over its own share of the batch, and tau chosen on the
  # training data for the sharper components it gives
  - {name: l2_own_share, dynamics: model, model: {components: 2, labelled: true, component_norm: own}, tau_share: 0.01}
  - {name: l2_taylor, dynamics: model, model: {components: 2, labelled: true, recipe: taylor, epochs: 500}, gibbs_steps: 30}
  - {name: l2_fallback, dynamics: model, model: {components: 2, labelled: true}, fallback: 0.1}
  - {name: l2_noise_t100, dynamics: model, model: {components: 2, labelled: true, history_noise: 1.0}, tau: 100.0}
  - {name: l2_decay_t100, dynamics: model, model: {components: 2, labelled: true, weight_decay: 2.0e-4}, tau: 100.0}
  - {name: l2_warmup_t100, dynamics: model, model: {components: 2, labelled: true, warmup_epochs: 5}, tau: 100.0}
  - {name: l2_bias_t100, dynamics: model, model: {components: 2, labelled: true, bias_init_scale: 0.01}, tau: 100.0}
  - {name: l2_lr10_t100, dynamics: model, model: {components: 2, labelled: true, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
  - {name: l2_g30_t100, dynamics: model, model: {components: 2, labelled: true}, gibbs_steps: 30, tau: 100.0}
  - {name: l2_final_t100, dynamics: model, model: {components: 2, labelled: true, final_mean_field: true}, tau: 100.0}
  - {name: l2_taylor_t100, dynamics: model, model: {components: 2, labelled: true, recipe: taylor, epochs: 500}, gibbs_steps: 30, tau: 100.0}
  - {name: l2_own_t100, dynamics: model, model: {components: 2, labelled: true, component_norm: own}, tau: 100.0}
  # departure: a tempered share of the proposal, tau_test 1 for most particles, tempered_tau 100 for the share
  - {name: l2_tempered05, dynamics: model, model: {components: 2, labelled: true}, tempered: 0.05}
  - {name: l2_tempered, dynamics: model, model: {components: 2, labelled: true}, tempered: 0.1}
  - {name: l2_tempered20, dynamics: model, model: {components: 2, labelled: true}, tempered: 0.2}
