# A kitchen drawer on a prismatic slide (Chapter 1: the seed's drawer experiments).
# The seed publishes no friction values; these are chosen so that static friction lies
# above Coulomb friction (motion starts abruptly) and the controller meets what a real
# drawer asks of it. The frame: origin at the handle when closed, x = pull direction.
object: drawer
kind: drawer
mass: 3.0                 # kg, moving part
load: 0.0                 # kg added
friction: {static: 10.0, coulomb: 6.0, viscous: 3.0, stribeck_velocity: 0.01}
travel: 0.35              # m
pose:
- [1.0, 0.0, 0.0, 0.60]
- [0.0, 1.0, 0.0, 0.00]
- [0.0, 0.0, 1.0, 0.45]
- [0.0, 0.0, 0.0, 1.00]
