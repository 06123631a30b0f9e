# Close the printer tray from 10 cm open (Figure 1.9), adaptive force controller Case I.
# The tray must be pushed home against the closing contact, whose position the robot does
# not know exactly (the seed's point): the attractor lies 2 cm behind the closed stop, so
# the controller keeps pressing, and the stop condition watches the tray's position
# instead of the (unreachable) attractor.
task: tray_closing
name: [printer_tray]
sequence: [1]
world: printer
robot: point             # the seed's Appendix A simulation: an end effector on the handle
limits: {force: 150.0, speed: 0.5, for: 0.05}   # the safety envelope: N (norm), m/s, s
initial_state: {printer_tray: {position: 0.10}}
segments:
- id: 1.0
  object: printer_tray
  attractor:                 # 2 cm behind the closed stop
  - [1.0, 0.0, 0.0, -0.02]
  - [0.0, 1.0, 0.0, 0.00]
  - [0.0, 0.0, 1.0, 0.00]
  - [0.0, 0.0, 0.0, 1.00]
  threshold: 0.010
  primitive: close_drawer
  stop: {all: [{position_past: {axis: x, value: 0.002, object: printer_tray}}, {speed_below: {value: 0.005, for: 0.2}}]}
  abort: {force_above: {axis: norm, value: 150.0}}
  timeout: 10.0
  parameters: {case: I, gamma: 100.0, omega_m: 300.0, omega: 20.0, k2: 5.0, mass_estimate0: 1.0,
               adaptation_deadband: 0.005}   # m/s: no adaptation at rest (noise), see README
