# Open the drawer, then close it, in the plan form (SPEC-FORMAT "Plans"): first try the
# seed's Case I (an LQR policy that assumes no friction) from a 1 kg guess within 3 s;
# should that fail, fall back to Case I from a 3 kg guess, with up to two more attempts;
# then close.
task: drawer_open_close_plan
name: [drawer]
world: drawer_cabinet
robot: point
limits: {force: 150.0, speed: 0.5, for: 0.05}
plan:
  sequence:
  - try_in_order:
    - timeout: {seconds: 3.0, do: {segment: 1, name: open_lqr}}
    - retry: {times: 2, do: {segment: 2}}
  - segment: 3
segments:
- id: 1.0                    # open, Case I
  object: drawer
  attractor:
  - [1.0, 0.0, 0.0, 0.10]
  - [0.0, 1.0, 0.0, 0.00]
  - [0.0, 0.0, 1.0, 0.00]
  - [0.0, 0.0, 0.0, 1.00]
  threshold: 0.010
  primitive: open_drawer
  stop: {all: [{attractor_reached: {}}, {speed_below: {value: 0.005, for: 0.2}}]}
  abort: {force_above: {axis: norm, value: 150.0}}
  timeout: 10.0
  parameters: {case: I, mass_estimate0: 1.0, adaptation_deadband: 0.005}
- id: 2.0                    # open, Case I from a heavier guess (the fallback)
  object: drawer
  attractor:
  - [1.0, 0.0, 0.0, 0.10]
  - [0.0, 1.0, 0.0, 0.00]
  - [0.0, 0.0, 1.0, 0.00]
  - [0.0, 0.0, 0.0, 1.00]
  threshold: 0.010
  primitive: open_drawer
  stop: {all: [{attractor_reached: {}}, {speed_below: {value: 0.005, for: 0.2}}]}
  abort: {force_above: {axis: norm, value: 150.0}}
  timeout: 10.0
  parameters: {case: I, mass_estimate0: 3.0, adaptation_deadband: 0.005}
- id: 3.0                    # close
  object: drawer
  attractor:
  - [1.0, 0.0, 0.0, 0.00]
  - [0.0, 1.0, 0.0, 0.00]
  - [0.0, 0.0, 1.0, 0.00]
  - [0.0, 0.0, 0.0, 1.00]
  threshold: 0.010
  primitive: close_drawer
  stop: {all: [{attractor_reached: {}}, {speed_below: {value: 0.005, for: 0.2}}]}
  abort: {force_above: {axis: norm, value: 150.0}}
  timeout: 10.0
  parameters: {case: I, mass_estimate0: 1.0, adaptation_deadband: 0.005}
