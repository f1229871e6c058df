# The intercept task (issue 48, docs/intercept.md): come within d_min of a target aircraft that flies straight,
# turns, weaves or evades (target_motion, default mixed). Every key and its meaning: ddpg_uav/envs/params.py,
# InterceptParams.
defaults:
  - intercept_schema
  - _self_
# Potential-based shaping keeps the optimal policy only with the agent's own discount: follow it.
shaping_gamma: ${agent.gamma}
