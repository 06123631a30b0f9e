# The pizza dough of the seed's Chapter 2: a ball of ~400 g on the table in front of the
# LWR, rolled into a flat disc (Figure 2.1). The seed publishes no material values; these
# are the world model's (world/dough.py): a plastic dough flowing above its yield
# pressure, its thinning rate set by the viscosity. The pose is where it lies (base frame).
object: dough
kind: dough
volume: 3.817e-4          # m^3, a ball of radius 45 mm
initial_radius: 0.055     # m, the footprint of the sagged ball (0.0095 m^2: phase 1)
pose:
- [1.0, 0.0, 0.0, 0.55]
- [0.0, 1.0, 0.0, 0.00]
- [0.0, 0.0, 1.0, 0.00]
- [0.0, 0.0, 0.0, 1.00]
