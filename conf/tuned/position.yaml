# @package _global_
# `make train TASK=position` with nothing else: the best settings we know for this task (the package defaults
# are Lillicrap et al.'s, which learn it slowly). An experiment preset or any override on the command line wins.
# experiment=best (conf/experiment/best.yaml, every choice explained there), and:
# - agent.gamma 0.999 (experiment=best: 0.99; the shaping discount follows): under potential-based shaping the
#   return of reaching the ring after T decisions exceeds that of never reaching it by gamma^T only. What a
#   half-trained policy fails are close starts (2.0-2.5 km, target off the nose) where it circles the ring;
#   their optimal flights take 84-194 decisions, so at 0.99 reaching is worth ~0.99^150 = 0.22 more than
#   circling, at 0.999 0.86: a difference the critic resolves sooner. Measured on seeds 0-4: the first 100%
#   validation at 20-30k transitions, against 45-55k at 0.99 on seeds 0-2 (docs/performance.md, "Time to a
#   working policy").
# - stop once a validation pass scores 100% (1000 validation starts): docs/results.md, "make train with no
#   arguments".
defaults:
  - /experiment/best
agent:
  gamma: 0.999
train:
  stop_at_success: 1.0
