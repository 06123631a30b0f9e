# A task of your own: open the shipped drawer half way, aiming at 7 cm and stopping as soon as
# it is past 5 cm (the controller stops short of its goal by up to F_static/K, here ~1 cm),
# and abort if the commanded force exceeds 80 N. Validate, load and run it with
#   knowexec kb validate docs/examples/open_halfway.yaml
#   knowexec kb load docs/examples/open_halfway.yaml
#   knowexec run open_halfway
task: open_halfway
name: [drawer]                 # the shipped drawer (knowledge/shipped/drawer/drawer.yaml)
sequence: [1]
world: drawer_cabinet
robot: point
limits: {force: 100.0, speed: 0.5, for: 0.05}
segments:
- id: 1
  object: drawer
  attractor:                   # 7 cm out along the drawer's pull axis
  - [1.0, 0.0, 0.0, 0.07]
  - [0.0, 1.0, 0.0, 0.00]
  - [0.0, 0.0, 1.0, 0.00]
  - [0.0, 0.0, 0.0, 1.00]
  threshold: 0.01
  primitive: open_drawer
  stop: {position_past: {axis: x, value: 0.05, object: drawer}}
  abort: {force_above: {axis: norm, value: 80.0, source: command}}
  timeout: 5.0
  parameters: {case: I, adaptation_deadband: 0.005}
