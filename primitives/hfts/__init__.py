"""Hierarchical Fingertip Space grasp planning (Appendix E, Hang et al. 2014, Sections III and VI-A)."""
