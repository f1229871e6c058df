# The paper's position task (section 4.1). Every key and its meaning: ddpg_uav/envs/params.py, PositionParams.
defaults:
  - position_schema
  - _self_
# Potential-based shaping keeps the optimal policy only with the agent's own discount: follow it.
shaping_gamma: ${agent.gamma}
