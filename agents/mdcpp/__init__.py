"""MDCPP: the paper's distributed coverage, as robot logic.

The pure algorithms (docs/algorithms.md), no SimPy, no messaging:

- :mod:`agents.mdcpp.cells`: the canonical cell order they all use;
- :mod:`agents.mdcpp.lloyd`: Algorithm 1, Lloyd's algorithm over cell centroids (initial goals);
- :mod:`agents.mdcpp.capacity`: capacity shares proportional to alpha;
- :mod:`agents.mdcpp.ccvt_swap`: Algorithm 2's random deal and pairwise heap swap, and a
  centralised reference partition used as the oracle for the distributed protocol;
- :mod:`agents.mdcpp.tour`: Algorithm 3's path, a nearest-neighbour tour with optional 2-opt.

The robot built on them (docs/protocol.md, "Where it is implemented"):
:class:`agents.mdcpp.agent.MdcppAgent` composes :mod:`~agents.mdcpp.offline`,
:mod:`~agents.mdcpp.driving`, the sides of a round (:mod:`~agents.mdcpp.discovery`,
:mod:`~agents.mdcpp.leader`, :mod:`~agents.mdcpp.member`, over :mod:`~agents.mdcpp.rounds`),
:mod:`~agents.mdcpp.messages`, :mod:`~agents.mdcpp.timers`, :mod:`~agents.mdcpp.latency`,
:mod:`~agents.mdcpp.backoff` and :mod:`~agents.mdcpp.control`.
"""
