# The 3-D position task (issue 47, docs/climb.md): reach a 500 m sphere around a point with the climb free, the
# action (a_h, a_v). Every key and its meaning: ddpg_uav/envs/params.py, Position3DParams.
defaults:
  - position3d_schema
  - _self_
# Potential-based shaping keeps the optimal policy only with the agent's own discount: follow it.
shaping_gamma: ${agent.gamma}
