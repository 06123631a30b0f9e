# The arm variant of drawer_opening (issue 3): the LWR holds the handle with a grip.
# Open the drawer 10 cm (the seed's goal) with the adaptive force controller, Case I:
# it tracks the trajectory of an LQR policy that assumes no friction (Figure 1.2).
task: drawer_opening_lwr
name: [drawer]
sequence: [1]
world: drawer_cabinet
robot: lwr               # the KUKA LWR 4 model: the same primitive, its force through Cartesian impedance
limits: {force: 150.0, speed: 0.5, for: 0.05}   # the safety envelope: N (norm), m/s, s
segments:
- id: 1.0
  object: drawer
  attractor:                 # 10 cm out along the drawer's pull axis
  - [1.0, 0.0, 0.0, 0.10]
  - [0.0, 1.0, 0.0, 0.00]
  - [0.0, 0.0, 1.0, 0.00]
  - [0.0, 0.0, 0.0, 1.00]
  threshold: 0.010
  primitive: open_drawer
  stop: {all: [{attractor_reached: {}}, {speed_below: {value: 0.005, for: 0.2}}]}
  abort: {any: [{force_above: {axis: norm, value: 150.0}},                   # sensed (the F/T)
                {force_above: {axis: norm, value: 150.0, source: command}}]}  # or commanded
  timeout: 10.0
  parameters: {case: I, gamma: 100.0, omega_m: 300.0, omega: 20.0, k2: 5.0, mass_estimate0: 1.0,
               adaptation_deadband: 0.005}   # m/s: no adaptation at rest (noise), see README
