# The endpoint task: the target point and entry heading together (the paper's title). Every key and its meaning:
# ddpg_uav/envs/params.py, EndpointParams.
defaults:
  - endpoint_schema
  - _self_
# Potential-based shaping keeps the optimal policy only with the agent's own discount: follow it.
shaping_gamma: ${agent.gamma}
