"""Make the five model files of ``table_2_3_rolling.yaml`` (Table 2.3 of the seed).

STAND-INS: these GMMs are fitted to a simple synthetic rolling trajectory so that the
shipped Table 2.3 example loads and runs; they are not learned from demonstrations. They
stay here until the dough-rolling learner (``learners/``) fits real ones from recorded
rolling demonstrations and writes them in the same LASA text layout.

Deterministic: fixed seed, fixed data, scikit-learn GaussianMixture with random_state=0.
Run from anywhere: ``python knowledge/shipped/examples/make_models.py``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from sklearn.mixture import GaussianMixture

from knowexec.knowledge.gmm import GaussianMixtureFile, write_lasa_gmm

HERE = Path(__file__).resolve().parent

SEED = 7
DT = 0.02


def demonstrations(rng: np.random.Generator, n: int = 6, steps: int = 150) -> list[dict[str, np.ndarray]]:
    """Synthetic rolling strokes: position and orientation errors decaying to the attractor."""
    a_pos = np.diag([2.5, 2.5, 4.0])
    a_rot = np.diag([3.0, 3.0, 3.0])
    demos = []
    for _ in range(n):
        e = rng.normal([0.12, -0.03, 0.03], [0.02, 0.01, 0.005])      # m, start relative to the attractor
        th = rng.normal([0.15, -0.10, 0.20], 0.03)                    # rad, axis-angle error
        rows = {k: [] for k in ("e", "v", "th", "w")}
        for _ in range(steps):
            v = -a_pos @ e + rng.normal(0, 0.002, 3)
            w = -a_rot @ th * (1.0 + 2.0 * np.linalg.norm(e)) + rng.normal(0, 0.005, 3)
            for k, x in (("e", e), ("v", v), ("th", th), ("w", w)):
                rows[k].append(x.copy())
            e, th = e + DT * v, th + DT * w
        demos.append({k: np.array(v) for k, v in rows.items()})
    return demos


def fit(data: np.ndarray, k: int) -> GaussianMixtureFile:
    gm = GaussianMixture(n_components=k, covariance_type="full", reg_covar=1e-8, random_state=0,
                         max_iter=500).fit(data)
    return GaussianMixtureFile(gm.weights_ / gm.weights_.sum(), gm.means_, gm.covariances_)


def main() -> None:
    rng = np.random.default_rng(SEED)
    d = {k: np.concatenate([x[k] for x in demonstrations(rng)]) for k in ("e", "v", "th", "w")}
    e, v, th, w = d["e"], d["v"], d["th"], d["w"]
    # coupling: (|position error|, z error) -> |orientation error|
    cpl = np.column_stack([np.linalg.norm(e, axis=1), e[:, 2], np.linalg.norm(th, axis=1)])
    # stiffness (N/m) stiffer as the error shrinks; force (N) pressing down along the stroke
    stiff = 300.0 + 700.0 * np.exp(-np.abs(e) / 0.03) + rng.normal(0, 5.0, e.shape)
    force = -(15.0 + 10.0 * np.exp(-(e[:, 0] / 0.05) ** 2)) + rng.normal(0, 0.3, len(e))
    out = {
        "masterGMM.txt": fit(np.column_stack([e, v]), 3),
        "slaveGMM.txt": fit(np.column_stack([th, w]), 3),
        "cplGMM.txt": fit(cpl, 3),
        "stiffnessGMM.txt": fit(np.column_stack([e, stiff]), 3),
        "forceGMM.txt": fit(np.column_stack([e[:, 0], force]), 3),
    }
    for name, gmm in out.items():
        write_lasa_gmm(HERE / name, gmm)
        print(f"wrote {HERE / name}: K={gmm.n_components}, D={gmm.dim}")


if __name__ == "__main__":
    main()
