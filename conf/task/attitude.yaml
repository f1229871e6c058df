# The paper's attitude task (section 4.2). Every key and its meaning: ddpg_uav/envs/params.py, AttitudeParams.
defaults:
  - attitude_schema
  - _self_
# Potential-based shaping keeps the optimal policy only with the agent's own discount: follow it.
shaping_gamma: ${agent.gamma}
