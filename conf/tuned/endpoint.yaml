# @package _global_
# `make train TASK=endpoint` with nothing else: experiment=best (the position task's tuned settings, every choice
# explained in conf/experiment/best.yaml), stopped once a validation pass scores 100% (1000 validation starts).
defaults:
  - /experiment/best
train:
  stop_at_success: 1.0
