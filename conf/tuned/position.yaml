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
#   - agent.extras.smooth_temporal 0.05: CAPS's temporal term (Mysore et al. 2021), the actor's command close to its
#     next decision's; the spatial term stays off (it spreads every turn's end over ~9 deg of bearing: time).
# - every seed learns (docs/seeds.md; why a seed fails: docs/why_seeds_fail.md): with the settings above alone,
#   2 of 7 fresh seeds loitered at 1-2% for the whole budget, their actor saturated at a full turn within the
#   first thousand updates. Measured on the tuning seeds 0-9 only (bench/amd-epyc-zen5/seed_tuning.json; the
#   evaluation seeds 1000-1019 were never looked at before the row in docs/seeds.md):
#   - agent.extras.n_steps 3: eq. (18)'s target sums three rewards and bootstraps three decisions on; seed 8, which
#     loiters at 2.1% with one-step targets, passes at 5k transitions;
#   - the stop then asks for a pass that is 100%, calm (train.max_command_rate 1.0 per second: three-step runs
#     otherwise stop at 5k as 45 g/s bang-bangs) and within 1.03x the minimum time (train.stop_at_time_ratio;
#     one seed stopped at 1.14x without it), and of the 100% passes best.pt keeps the calm shortest
#     (train.prefer_shorter_flights): seeds 0-9 each stop at 5-25k transitions, best.pt 100% of the test starts
#     at 1.003-1.031x, 0.22-0.63 per second;
#   - the restart rule (train.restart_below 1.0 after 30k transitions, at most 3 restarts): an attempt that has
#     not met that stop by 30k starts over as a fresh member seeded from (seed, attempt), so one trapped
#     initialisation costs 30k transitions, not the run (no tuning seed needed one).
defaults:
  - /preset/best
agent:
  gamma: 0.999
  extras:
    smooth_temporal: 0.05
    n_steps: 3
task:
  step_turn_obs: true
  w_overload: 0.0
train:
  stop_at_success: 1.0
  stop_at_time_ratio: 1.03
  max_command_rate: 1.0
  prefer_shorter_flights: true
  restart_below: 1.0
  restart_after: 30000
