# imCRBM study, screening stage (docs/RESULTS.md "The imCRBM as the paper trains it"): the 30 Hz
# walk -> jog transition of configs/transition_35.yaml (spliced, 4-frame blend), 3 runs per row.
# One ingredient of Taylor's released recipe at a time from the base (the imCRBM-2L with the paper's
# settings at 500 epochs, tracked at tau_test = 1), then the full recipe; the CRBM and the Baseline
# as references. Prediction-only variants (tau, G, start noise, final pass, fallback) share the
# base's prior. Regenerate: fasttrack sweep configs/study_screen_35.yaml --workers 2
name: study_screen_35
output: ../runs/study_screen_35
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
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  - {name: crbm_taylor, dynamics: model, model: {recipe: taylor, epochs: 500}, gibbs_steps: 30}
  # imCRBM-2L (labelled walk / jog), the paper's settings: the base of the screen
  - {name: l2, dynamics: model, model: {components: 2, labelled: true}}
  # test temperature
  - {name: l2_tau10, dynamics: model, model: {components: 2, labelled: true}, tau: 10.0}
  - {name: l2_tau100, dynamics: model, model: {components: 2, labelled: true}, tau: 100.0}
  # departure: tau chosen on the training data (the runner-up component drawn with probability 0.01
  # at the median training history; fasttrack.models.energy.share_temperature)
  - {name: l2_share, dynamics: model, model: {components: 2, labelled: true}, tau_share: 0.01}
  # Taylor's learning ingredients, one at a time
  - {name: l2_noise, dynamics: model, model: {components: 2, labelled: true, history_noise: 1.0}}
  - {name: l2_decay, dynamics: model, model: {components: 2, labelled: true, weight_decay: 2.0e-4}}
  - {name: l2_warmup, dynamics: model, model: {components: 2, labelled: true, warmup_epochs: 5}}
  - {name: l2_bias, dynamics: model, model: {components: 2, labelled: true, bias_init_scale: 0.01}}
  - {name: l2_lr10, dynamics: model, model: {components: 2, labelled: true, lr: 1.0e-2, lr_A: 1.0e-4}}
  # genmix's prediction, one option at a time
  - {name: l2_g30, dynamics: model, model: {components: 2, labelled: true}, gibbs_steps: 30}
  - {name: l2_final, dynamics: model, model: {components: 2, labelled: true, final_mean_field: true}}
  - {name: l2_start, dynamics: model, model: {components: 2, labelled: true, start_noise: 0.01}}
  # all of Taylor's recipe (learning and genmix, G = 30) at 500 epochs
  - {name: l2_taylor, dynamics: model, model: {components: 2, labelled: true, recipe: taylor, epochs: 500}, gibbs_steps: 30}
  # beyond the paper: a tenth of the particles moved by the Baseline's diffusion
  - {name: l2_fallback, dynamics: model, model: {components: 2, labelled: true}, fallback: 0.1}
  # beyond the paper: each component's statistics over its own share of the batch
  - {name: l2_own, dynamics: model, model: {components: 2, labelled: true, component_norm: own}}
  # imCRBM-10U, the paper's settings and the full recipe
  - {name: u10, dynamics: model, model: {components: 10}}
  - {name: u10_taylor, dynamics: model, model: {components: 10, recipe: taylor, epochs: 500}, gibbs_steps: 30}
  # the same ingredients at tau_test = 100 (= tau_learn; the only test temperature at which the
  # labelled mixture switches on this take, see docs/RESULTS.md)
  - {name: l2_noise_t100, dynamics: model, model: {components: 2, labelled: true, history_noise: 1.0}, tau: 100.0}
  - {name: l2_decay_t100, dynamics: model, model: {components: 2, labelled: true, weight_decay: 2.0e-4}, tau: 100.0}
  - {name: l2_warmup_t100, dynamics: model, model: {components: 2, labelled: true, warmup_epochs: 5}, tau: 100.0}
  - {name: l2_bias_t100, dynamics: model, model: {components: 2, labelled: true, bias_init_scale: 0.01}, tau: 100.0}
  - {name: l2_lr10_t100, dynamics: model, model: {components: 2, labelled: true, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
  - {name: l2_g30_t100, dynamics: model, model: {components: 2, labelled: true}, gibbs_steps: 30, tau: 100.0}
  - {name: l2_final_t100, dynamics: model, model: {components: 2, labelled: true, final_mean_field: true}, tau: 100.0}
  - {name: l2_start_t100, dynamics: model, model: {components: 2, labelled: true, start_noise: 0.01}, tau: 100.0}
  - {name: l2_taylor_t100, dynamics: model, model: {components: 2, labelled: true, recipe: taylor, epochs: 500}, gibbs_steps: 30, tau: 100.0}
  - {name: l2_fallback_t100, dynamics: model, model: {components: 2, labelled: true}, fallback: 0.1, tau: 100.0}
  - {name: l2_own_t100, dynamics: model, model: {components: 2, labelled: true, component_norm: own}, tau: 100.0}
  # imCRBM-10U with the settings of docs/RESULTS.md section 5 (10x rates, tracked at tau = 100)
  - {name: u10_s5, dynamics: model, model: {components: 10, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
  - {name: u10_taylor_t100, dynamics: model, model: {components: 10, recipe: taylor, epochs: 500}, gibbs_steps: 30, tau: 100.0}
  # departure: a tempered share of the proposal, tau_test 1 for most particles, tempered_tau 100 for the share
  - {name: l2_tempered05, dynamics: model, model: {components: 2, labelled: true}, tempered: 0.05}
  - {name: l2_tempered, dynamics: model, model: {components: 2, labelled: true}, tempered: 0.1}
  - {name: l2_tempered20, dynamics: model, model: {components: 2, labelled: true}, tempered: 0.2}
