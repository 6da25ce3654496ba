"""The kernel: the world a run happens in, and the loop that steps it.

Grid targets, the robots' bodies and their motion, the ownership ledger and trace, the two
lower bounds on the expected coverage time (fluid and blind), and
:class:`~mdcpp_sim.kernel.simulation.Simulation`, which steps the world, the bus
(:mod:`mdcpp_sim.comm`) and a team of agent hosts (:mod:`mdcpp_sim.deploy`) together.
The rule: no robot logic here; the kernel knows agents only through the step protocol.
"""
