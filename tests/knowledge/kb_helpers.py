"""Shared constants and helpers of the knowledge tests (imported by conftest and the tests)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from knowexec.knowledge.gmm import GaussianMixtureFile

REPO = Path(__file__).resolve().parents[2]
PANCAKE = REPO.parent / "shared/data/robohow-pancake"
SHIPPED = REPO / "knowledge" / "shipped"
TABLE_2_3 = SHIPPED / "examples" / "table_2_3_rolling.yaml"


def tiny_gmm(k: int = 2, d: int = 6, seed: int = 0) -> GaussianMixtureFile:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(k, d, d))
    covs = np.einsum("kij,klj->kil", a, a) + 0.1 * np.eye(d)
    pri = rng.uniform(1, 2, k)
    return GaussianMixtureFile(pri / pri.sum(), rng.normal(size=(k, d)), covs)


SEGMENT = """\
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
  - {name: master.gmm, dt: 0.02, gmmtype: Master,
     input: {type: Position, dim: [x, y, z]}, output: {type: Velocity, dim: [x, y, z]}}
  - {name: slave.gmm, dt: 0.02, gmmtype: Slave,
     input: {type: Orientation, dim: [x, y, z]}, output: {type: Velocity, dim: [x, y, z]}}
  - {name: cpl.gmm, dt: 0.02, gmmtype: Coupling,
     input: {type: Other, dim: ['*', '*']}, output: {type: Other, dim: ['*']}}
- modeltype: GMR
  modelfile:
  - {name: force.txt,
     input: {type: Position Error, dim: [x]}, output: {type: Force, dim: [z]}}
"""

#: A two-segment task: segment 1 from reach.yaml (SEGMENT with id 1.0), segment 2 inline,
#: with a nested stop condition (any of attractor, all of elapsed and slow).
TASK = """\
task: roll
name: [dough]
sequence: [1, 2]
segments:
- reach.yaml
- {id: 2, object: dough, attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], threshold: 0.01,
   stop: {any: [{attractor_reached: {}}, {all: [{elapsed: {seconds: 3}}, {speed_below: {value: 0.01}}]}]}}
"""


def quads(kb) -> set[str]:
    """The store's N-Quads lines (to compare a store before and after)."""
    return set(kb.export("nquads").splitlines())
