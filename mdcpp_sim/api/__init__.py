"""What robot logic may import: geometry, the robot's interfaces, leg parts, random streams.

The one rule of this folder: it imports nothing else from ``mdcpp_sim``. Agents (the
``agents`` package) import only from here, which is what lets the same agent run in the kernel's
process or in a process of its own (a test enforces both rules).
"""
