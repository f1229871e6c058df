# @package _global_
# `make train TASK=endpoint` with nothing else: experiment=best (the position task's tuned settings, every choice
# explained in conf/experiment/best.yaml), stopped once a validation pass scores 100% (1000 validation starts), and
# agent.gamma 0.998 (the shaping discount follows): an 80 s flight is 800 decisions, and the success bonus of a
# long flight fades as gamma^T. Measured (docs/endpoint.md, with the heading_fade potential then the default):
# best.pt 96.0 / 92.3 / 87.7% of the test starts on seeds 0 / 1 / 2, against 79.4% (seed 0) at 0.99, 84.2% at
# 0.995 and 62.5% at 0.999. The shaping potential is the env's default, task.potential=approach_path.
defaults:
  - /experiment/best
agent:
  gamma: 0.998
train:
  stop_at_success: 1.0
