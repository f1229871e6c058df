# @package _global_
# `make train TASK=position` with nothing else: the best settings we know for this task (the package defaults
# are Lillicrap et al.'s, which learn it slowly). An experiment preset or any override on the command line wins.
# experiment=best (conf/experiment/best.yaml, every choice explained there), and stop once a validation pass
# scores 100% (1000 validation starts): measured in docs/results.md, "make train with no arguments".
defaults:
  - /experiment/best
train:
  stop_at_success: 1.0
