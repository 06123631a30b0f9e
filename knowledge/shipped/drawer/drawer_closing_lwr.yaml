# The arm variant of drawer_closing (issue 3): the LWR holds the handle with a grip.
# Close the drawer from 10 cm open, adaptive force controller Case I.
task: drawer_closing_lwr
name: [drawer]
sequence: [1]
world: drawer_cabinet
robot: lwr               # the KUKA LWR 4 model: the same primitive, its force through Cartesian impedance
limits: {force: 150.0, speed: 0.5, for: 0.05}   # the safety envelope: N (norm), m/s, s
initial_state: {drawer: {position: 0.10}}   # the drawer starts 10 cm open
segments:
- id: 1.0
  object: drawer
  attractor:                 # back to closed
  - [1.0, 0.0, 0.0, 0.00]
  - [0.0, 1.0, 0.0, 0.00]
  - [0.0, 0.0, 1.0, 0.00]
  - [0.0, 0.0, 0.0, 1.00]
  threshold: 0.010
  primitive: close_drawer
  stop: {all: [{attractor_reached: {}}, {speed_below: {value: 0.005, for: 0.2}}]}
  abort: {any: [{force_above: {axis: norm, value: 150.0}},                   # sensed (the F/T)
                {force_above: {axis: norm, value: 150.0, source: command}}]}  # or commanded
  timeout: 10.0
  parameters: {case: I, gamma: 100.0, omega_m: 300.0, omega: 20.0, k2: 5.0, mass_estimate0: 1.0,
               adaptation_deadband: 0.005}   # m/s: no adaptation at rest (noise), see README
