"""MDCPP's pure algorithms (``docs/algorithms.md``): no SimPy, no messages, no state.

:mod:`.cells` (the canonical cell order), :mod:`.lloyd` (Algorithm 1: Lloyd's goals),
:mod:`.capacity` (capacity shares), :mod:`.ccvt_swap` (Algorithm 2's deal and heap swaps, and the
centralised reference), :mod:`.tour` (Algorithm 3's path), :mod:`.offline` (the first partition
every robot computes alike) and :mod:`.estimates` (a robot's online estimates of its paces).
"""
