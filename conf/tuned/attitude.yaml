# @package _global_
# `make train TASK=attitude` with nothing else: experiment=best, stopped at the first validation pass (1000
# validation starts) that scores 100% with flights within 1.02x the minimum time on average, within the 30k-
# transition budget; of the 100% passes best.pt keeps the one with the shortest validation flights.
# - Stopping at the first 100% pass alone handed back flights 1.02-1.52x the minimum time on fresh seeds (median
#   1.16x). With train.stop_at_time_ratio 1.02 and train.prefer_shorter_flights, the tuning seeds 0-9 each stop at
#   5-20k transitions, best.pt 100% of the test starts at 1.014-1.021x (bench/amd-epyc-zen5/seed_tuning.json,
#   label att_*). Fresh seeds 1000-1019: docs/seeds.md (make seeds TASK=attitude).
defaults:
  - /preset/best
train:
  total_steps: 30000
  stop_at_success: 1.0
  stop_at_time_ratio: 1.02
  prefer_shorter_flights: true
