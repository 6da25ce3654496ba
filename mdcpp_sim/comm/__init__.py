"""The robots' communication: envelopes, keys, the zenoh session, link models, router, bus.

The rule: robots talk only through zenoh key expressions; the router decides who hears what and
when, and the bus makes that repeatable under the simulated clock (``docs/bus.md``).
"""
