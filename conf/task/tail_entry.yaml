# The tail-entry task (issue 48, docs/intercept.md): enter a target aircraft's six o'clock, range <= d_min in its
# rear hemisphere with our heading within heading_tolerance of its own. Every key and its meaning:
# ddpg_uav/envs/params.py, TailEntryParams.
defaults:
  - tail_entry_schema
  - _self_
# Potential-based shaping keeps the optimal policy only with the agent's own discount: follow it.
shaping_gamma: ${agent.gamma}
