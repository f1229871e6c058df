# @package _global_
# task=gym: any Gymnasium env. We have tuned nothing for an arbitrary env, so it trains the package defaults
# (Lillicrap et al.'s settings, ddpg_uav/agent/hyperparams.py and ddpg_uav/config.py).
