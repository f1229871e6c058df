# The 3-D endpoint task (issue 47, docs/climb.md): the 3-D position task's sphere entered on a heading within
# heading_tolerance of psi_T. Every key and its meaning: ddpg_uav/envs/params.py, Endpoint3DParams.
defaults:
  - endpoint3d_schema
  - _self_
# Potential-based shaping keeps the optimal policy only with the agent's own discount: follow it.
shaping_gamma: ${agent.gamma}
