# A task on the toy world of docs/examples/track_plugin.py (load and run it with --plugin).
task: toy_reach
name: [beacon]
world: toy_track
robot: toy_point
limits: {speed: 0.25, for: 0.1}
plan:
  sequence:
  - name: go
    segment: 1
segments:
- id: 1
  object: beacon
  attractor: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  threshold: 0.01
  primitive: toy_go
  parameters: {gain: 3.0}
  stop: {near_object: {object: beacon, within: 0.01}}
  timeout: 20.0
---
object: beacon
kind: rigid
pose: [[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
