# @package _global_
# `make train TASK=attitude` with nothing else: experiment=best, stopped once a validation pass scores 100%
# (1000 validation starts), within the 30k-transition budget the results table uses for this task. Measured in
# docs/results.md, "make train with no arguments": it stops at 5-10k transitions; the time over the optimum is
# then 1.016-1.089 (at the full 30k, 1.014-1.022).
defaults:
  - /preset/best
train:
  total_steps: 30000
  stop_at_success: 1.0
