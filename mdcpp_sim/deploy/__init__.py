"""Where robots' agents run: agent hosts, the step protocol, local and remote teams.

Every agent runs in an :class:`~mdcpp_sim.deploy.agent_host.AgentHost`, stepped by the kernel
through a team: :mod:`~mdcpp_sim.deploy.local_team` (in the kernel's process) or
:mod:`~mdcpp_sim.deploy.remote_team` (in processes of their own). The rule: the agent side
(hosts, ``mdcpp agent``) never imports the kernel or the router (a test enforces it).
"""
