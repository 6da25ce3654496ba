"""What MDCPP's options choose, one idea a module (``docs/protocol.md``): how rounds form
(:mod:`.pairwise`: Algorithm 2's literal exchanges), what idle robots do (:mod:`.rendezvous`),
failures and beacons (:mod:`.failures`, :mod:`.teammates`), and when a robot decides
(:mod:`.control`).
"""
