"""Hierarchical Fingertip Space grasp planning (Appendix E, Hang et al. 2014, Sections III and VI-A).

* ``fingertip_space``: eqs. 1-2 (curvature filter, logistic penalties);
* ``hierarchy``: eqs. 3-8 (GP / thin-plate partitioning, node means, hop-h edges);
* ``graph``: eqs. 9-12 (the product graph of 3 contacts, drawn lazily);
* ``quality``: the epsilon metric Q (a fast exact path and the qhull reference);
* ``reachability``: eqs. 13-14 and the adaptability A (the table of hand configurations, its cache);
* ``planner``: eq. 16 and Alg. 1 (``build_hfts``, ``plan_grasp`` -> ``GraspPlan``).
"""
from knowexec.primitives.hfts.planner import GraspPlan, ObjectCollider, build_hfts, plan_grasp
from knowexec.primitives.hfts.quality import epsilon_qhull, epsilon_quality
from knowexec.primitives.hfts.reachability import ReachabilityTable, reachability_table

__all__ = ["GraspPlan", "ObjectCollider", "ReachabilityTable", "build_hfts", "epsilon_qhull", "epsilon_quality",
           "plan_grasp", "reachability_table"]
