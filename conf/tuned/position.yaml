# @package _global_
# `make train TASK=position` with nothing else: the best settings we know for this task (the package defaults
# are Lillicrap et al.'s, which learn it slowly). An experiment preset or any override on the command line wins.
# experiment=best (conf/preset/best.yaml, every choice explained there), and:
# - agent.gamma 0.999 (experiment=best: 0.99; the shaping discount follows): under potential-based shaping the
#   return of reaching the ring after T decisions exceeds that of never reaching it by gamma^T only. What a
#   half-trained policy fails are close starts (2.0-2.5 km, target off the nose) where it circles the ring;
#   their optimal flights take 84-194 decisions, so at 0.99 reaching is worth ~0.99^150 = 0.22 more than
#   circling, at 0.999 0.86: a difference the critic resolves sooner. Measured on seeds 0-4: the first 100%
#   validation at 20-30k transitions, against 45-55k at 0.99 on seeds 0-2 (docs/performance.md, "Time to a
#   working policy").
# - stop once a validation pass scores 100% (1000 validation starts): docs/results.md, "make train with no
#   arguments".
# - a flyable command at near-optimal time (docs/results.md, "CAPS's temporal term alone"; seeds 0-4: 100%
#   success each, 1.008x the optimum on average against 1.025x, the command 35x calmer, 0.26 against 9.0 g/s):
#   - task.step_turn_obs: the bearing again in units of one decision's full-rate turn, so the decision that ends
#     a turn is not squeezed into 0.6% of eq. (6)'s bearing / pi;
#   - task.w_overload 0: under shaping eq. (11)'s overload term is half of the potential and cancels out of
#     the return, leaving the critic a term to learn and nothing to gain from it;
#   - agent.smooth_temporal 0.05: CAPS's temporal term (Mysore et al. 2021), the actor's command close to its
#     next decision's; the spatial term stays off (it spreads every turn's end over ~9 deg of bearing: time).
defaults:
  - /preset/best
agent:
  gamma: 0.999
  smooth_temporal: 0.05
task:
  step_turn_obs: true
  w_overload: 0.0
train:
  stop_at_success: 1.0
