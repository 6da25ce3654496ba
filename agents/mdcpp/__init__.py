"""MDCPP's pure algorithms (docs/algorithms.md): no SimPy, no messaging.

- :mod:`agents.mdcpp.lloyd`: Algorithm 1, Lloyd's algorithm over cell centroids (initial goals);
- :mod:`agents.mdcpp.capacity`: capacity shares proportional to alpha;
- :mod:`agents.mdcpp.ccvt_swap`: Algorithm 2's random deal and pairwise heap swap, and a
  centralised reference partition used as the oracle for the distributed protocol;
- :mod:`agents.mdcpp.tour`: Algorithm 3's path, a nearest-neighbour tour with optional 2-opt.

The distributed protocol agent builds on these. Semantics and choices: ``docs/algorithms.md``.
"""
