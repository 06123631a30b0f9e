# Plan a fingertip grasp on bottle1 in the HFTS, reach and close (segment 1); then lift it 8 cm
# and hold it with the object-level impedance controller while pepper is poured in, the learned
# grasp-stability estimator in the loop adapting the grasp stiffness or relocating a fingertip
# (Appendix E, Sections IV-V; the supported-weight test of its Fig. 17). The hold ends when the
# pour is done (60 s: succeeded) or when adaptation gives out (failed): the grasp predicted
# unstable for 2 s (the seed's criterion) or the object slips 2 cm in the hand. `knowexec run
# grasp_and_hold` then prints the weight it held. The model is the one `knowexec grasp train`
# wrote (models/grasp_stability/: trained in simulation on Table I's objects and weights and on
# the planned grasps of the six test objects, empty to 100 g of pepper; `fall_loglik` -18.1):
#   knowexec grasp train --out A; knowexec grasp train --objects bottle1 bottle2 jug rivella milk spray
#     --table-size 1000000 --out B; knowexec grasp train --dataset A/dataset.npz B/dataset.npz
#     --bounds all --fit-on all --out C
# Unstable below the fall level plus a margin, -18.1 + 10 = -8.1 (Appendix E: objects fell below -130,
# unstable below -100, a margin of 30 on a scale ~20 times wider: eq. 3's [a, b] was [-708, -35],
# this model's is [26, 39]). The grip: K = 60 N/m (bottle1's least holding stiffness empty) and
# L = 0.4 |dp| (inside the training trials' 0.35-0.46), after the fingers have closed for a while (2 s into the
# reach and close, as the training trials' 0.3 s of closing).
task: grasp_and_hold
name: [bottle1]
world: grasp_table
robot: allegro
initial_state: {bottle1: {pour_start: 4.0, pour_rate: 0.004, pour_limit: 0.25}}
sequence: [1, 2]
segments:
  - id: 1
    object: bottle1
    primitive: hfts_grasp
    attractor: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    threshold: 0.01
    stop: {all: [{fingertips_touching: {count: 3, force: 0.3}}, {elapsed: {seconds: 2.0}}]}
    timeout: 10
    parameters: {seed: 0, max_runs: 10}
  - id: 2
    object: bottle1
    primitive: grasp_hold
    attractor: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    threshold: 0.01
    stop: {elapsed: {seconds: 60}}
    abort:
      any:
        - {stable_below: {log_likelihood: -8.1, for: 2.0}}
        - {object_dropped: {object: bottle1, distance: 0.02, after: 1.0}}
    timeout: 65
    parameters:
      palm_displacement: [0, 0, 0.08]
      grasp_stiffness: [60, 60, 60]
      rest_fraction: 0.4
      adaptation: hfts
      fall_margin: 10
    model:
      - modeltype: grasp_stability
        modelfile:
          - {name: models/grasp_stability/gmm.txt,
             input: {type: Grasp, dim: [K1, K2, K3, L1, L2, L3, S1, S2, S3, S4, S5, S6, S7, S8]},
             output: {type: Likelihood, dim: [p]}}
          - {name: models/grasp_stability/stability.json,
             input: {type: Tactile, dim: [S]}, output: {type: Grasp, dim: [S1, S2, S3, S4, S5, S6, S7, S8]}}
