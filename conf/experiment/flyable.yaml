# @package _global_
# experiment=flyable: the position policy an engineer would fly (docs/results.md, "A pull on the actor's
# preactivation ... and a limit on the kept command"; seeds 0-4: 100% success each, 1.004-1.006x the optimal
# time, the command as calm as pure pursuit's on the same starts). Built on `make train TASK=position`'s own
# settings (conf/tuned/position.yaml), which it keeps, and measured on that task only. ddpg_uav/policies/
# position.pt is its seed 0.
# - agent.extras.symmetric_actor: mu(-s) = -mu(s) by construction, so the command has no bias on the line of sight
#   to correct and snap back from once aligned;
# - agent.extras.smooth_temporal 0.3: CAPS's temporal term, six times the default's;
# - agent.extras.preactivation_l2 1e-3 with agent.extras.preactivation_bound 3: a pull on the actor's output
#   before its tanh beyond abs(z) = 3, so a saturated full-rate bang-bang (where 1 - mu^2 = 0 and no other
#   gradient reaches the actor) is pulled back to where eq. (21) and CAPS act, and a full-rate turn is not;
# - task.time_cost 1e-3: a price on each decision outside the shaping potential, so a calm command does not
#   buy its calm with time;
# - train.max_command_rate 0.195 with train.prefer_shorter_flights: of the validation passes that score best,
#   best.pt keeps one whose command moves at most 0.195 g per second, the shortest flights of those;
# - the run stops at the first validation pass that scores 100%, is that calm and flies within 1.008x the
#   optimum on average (train.stop_at_time_ratio), else after 150k transitions: the calm passes come after the
#   first successful ones, at 20k / 50k / 90k / 40k / 145k transitions on seeds 0-4 (mean 69k).
agent:
  extras:
    n_steps: 1  # the position default's three-step returns (since 2026-12-25) are not part of this preset
    symmetric_actor: true
    smooth_temporal: 0.3
    preactivation_l2: 1.0e-3
    preactivation_bound: 3.0
task:
  time_cost: 1.0e-3
train:
  total_steps: 150000
  stop_at_success: 1.0
  stop_at_time_ratio: 1.008
  prefer_shorter_flights: true
  max_command_rate: 0.195
  restart_below: null  # nor its restart rule
