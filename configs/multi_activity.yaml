# Issue 12: real, unscripted transitions between exercises (CMU subject 13, the "mocap6" takes, 30 Hz).
# Priors are trained on the whole of take 13_30 (JumpJack -> Twist -> KneeRaise -> Squat -> Jog in place,
# 20.6 s), labelled per frame from truelabels/13_30.txt (one code per 0.1 s; fasttrack.motion.labels).
# The test take is part of the other take, 13_31, frames 350:575 at 30 Hz (11.7-19.2 s, 225 frames):
# Twist (1.7 s) -> Jog in place (3.7 s) -> ArmCircle (2.1 s, an exercise absent from training), with the
# real transitions between them; its per-exercise segments come from truelabels/13_31.txt.
# No ASF for subject 13 exists: 35.asf (subject 35) stands in, so limb lengths differ by a few cm and
# the feet can float or sink a little (data/mocap/cmu/README.md). Not synthetic.
# Baseline, CRBM, imCRBM-5L (labelled by exercise: 5 distinct labels in 13_30) and imCRBM-10U;
# 4 cameras, 1000 particles, 10 runs. The Baseline's diffusion is doubled for 30 Hz (as transition_35).
name: multi_activity
output: ../runs/multi_activity
seed: 0

data:
  fps: 30
  train:
    - {file: ../data/mocap/cmu/mocap6/13_30.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: exercise, labels: ../data/mocap/cmu/mocap6/truelabels/13_30.txt}
  test:
    - {file: ../data/mocap/cmu/mocap6/13_31.amc, skeleton: ../data/mocap/cmu/amc/35/35.asf, label: exercise, start: 350, stop: 575, labels: ../data/mocap/cmu/mocap6/truelabels/13_31.txt}

model:
  precision: float64     # prediction dtype the tables of docs/RESULTS.md were made with (default float32)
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
  runs: 10

methods:
  - {name: baseline, dynamics: baseline}
  - {name: crbm, dynamics: model}
  # imCRBM-KL: one component per exercise label of the training take (jumpjack, twist, kneeraise, squat, jog)
  - {name: imcrbm5l, dynamics: model, model: {components: 5, labelled: true}}
  # imCRBM-10U: 10x the paper's rates (each of 10 components gets ~1/10 of a mini-batch's statistics),
  # 500 epochs, tracked at the learning temperature tau = 100 (docs/RESULTS.md section 5)
  - {name: imcrbm10u, dynamics: model, model: {components: 10, epochs: 500, lr: 1.0e-2, lr_A: 1.0e-4}, tau: 100.0}
