# DDPG (section 3.3, Table 1). Every key and its meaning: ddpg_uav/agent/hyperparams.py, AgentConfig.
defaults:
  - ddpg_schema
  - _self_
