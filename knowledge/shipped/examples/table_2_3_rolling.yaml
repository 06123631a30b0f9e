# Table 2.3 of the seed: the "rolling" segment of the "dough rolling" task, as a segment
# spec (Table 2.1 format). The seed's table spells the key "gmmttype"; the format's name
# is "gmmtype". The five model files are stand-ins made by make_models.py (see there).
id: 2.0
object: dough
attractor:
- [-1.0, 0.0, 0.0, 0.10]
- [0.0, 1.0, 0.0, -0.10]
- [0.0, 0.0, -1.0, 0.24]
- [0.0, 0.0, 0.0, 1.00]
threshold: 0.002
model:
- modeltype: CDS
  modelfile:
  - {name: masterGMM.txt, dt: 0.02, gmmtype: Master,
     input: {type: Position, dim: [x, y, z]}, output: {type: Velocity, dim: [x, y, z]}}
  - {name: slaveGMM.txt, dt: 0.02, gmmtype: Slave,
     input: {type: Orientation, dim: [x, y, z]}, output: {type: Velocity, dim: [x, y, z]}}
  - {name: cplGMM.txt, dt: 0.02, gmmtype: Coupling,
     input: {type: Other, dim: ['*', '*']}, output: {type: Other, dim: ['*']}}
- modeltype: GMR
  modelfile:
  - {name: stiffnessGMM.txt, dt: 0.02,
     input: {type: Position Error, dim: [x, y, z]}, output: {type: Stiffness, dim: [x, y, z]}}
- modeltype: GMR
  modelfile:
  - {name: forceGMM.txt, dt: 0.02,
     input: {type: Position Error, dim: [x]}, output: {type: Force, dim: [z]}}
