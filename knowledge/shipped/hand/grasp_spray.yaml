# Plan a fingertip grasp on the spray bottle in the HFTS (Appendix E, Alg. 1), reach and close
# (until three fingertips press), then lift it 8 cm with the grip held (until it rose 4 cm).
# The first run builds the hand's reachability table (10^6 configurations, ~2 minutes) and caches it.
task: grasp_spray
name: [spray]
world: grasp_table
robot: allegro
sequence: [1, 2]
segments:
  - id: 1
    object: spray
    primitive: hfts_grasp
    attractor: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    threshold: 0.01
    stop: {fingertips_touching: {count: 3, force: 0.3}}
    timeout: 10
    parameters: {seed: 0, max_runs: 10}
  - id: 2
    object: spray
    primitive: hand_move
    attractor: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    threshold: 0.01
    stop: {object_raised: {object: spray, height: 0.04}}
    timeout: 4
    parameters: {displacement: [0, 0, 0.08]}
