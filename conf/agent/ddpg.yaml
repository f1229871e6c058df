# DDPG (section 3.3, Table 1). Every key and its meaning: ddpg_uav/agent/ddpg.py, AgentConfig.
defaults:
  - ddpg_schema
  - _self_
