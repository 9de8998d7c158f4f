# Issue 12: a take that starts from standing: stand -> walk -> run at 60 Hz (CMU BVH as in transition_60).
# Priors trained as in transition_60.yaml but with subject 02's walk 02_02 in place of 02_01 (02_01 is
# the test walk here, being the longest subject-02 walk) and three SYNTHETIC standing clips (label stand,
# from 07_01, 07_06 and 02_02: each take's double-support frame held 3 s with a seeded 5 mm postural
# sway; fasttrack.motion.join.standing_clip), so that standing is in the training data.
# The test sequence is SYNTHETIC (fasttrack.motion.join.phase_join_clips, method phase): subject 02
# standing (02_01's double-support pose within frames 0:25, held 2.5 s with sway) -> walk 02_01 -> jog
# 02_03, each join phase-matched and time-warped with the root speed ramped from 0 to ~1.2 m/s, then
# to ~2.6 m/s. Flagged synthetic; stand/walk/jog segments split mid-blend.
name: stand_walk_run
output: ../runs/stand_walk_run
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
  precision: float64     # prediction dtype the tables of docs/RESULTS.md were made with (default float32)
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
  runs: 10

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  # imCRBM-3L: labelled by the three training labels (walk, jog, stand; a 2-component labelled prior cannot hold 3)
  - {name: imcrbm3l, dynamics: model, model: {components: 3, labelled: true}}
  # imCRBM-10U: 10x the paper's rates (each of 10 components gets ~1/10 of a mini-batch's statistics),
  # 500 epochs, tracked at the learning temperature tau = 100 (docs/RESULTS.md section 5)
  - {name: imcrbm10u, dynamics: model, model: {components: 10, epochs: 500, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
  # the same labelled prior, tracked at its learning temperature (per-method test-time tau)
  - {name: imcrbm3l_t100, dynamics: model, model: {components: 3, labelled: true}, tau: 100.0}
