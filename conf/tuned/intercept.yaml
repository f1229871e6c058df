# @package _global_
# `make train TASK=intercept` with nothing else (issue 48, docs/intercept.md "Training"). Tuned on seeds 0-2 only
# (bench/amd-epyc-avx2/intercept_tuning.json: every pass of every run); the fresh seeds 1000+ of docs/seeds.md were
# not looked at before their row. The position task's tuned settings (conf/tuned/position.yaml, every choice
# explained there) over experiment=best (conf/preset/best.yaml), with:
# - agent.gamma 0.998 (the shaping discount follows), as the endpoint task's: the guidance laws' flights take
#   25-100 s (docs/intercept.md), 250-1000 decisions, and the success bonus fades as gamma^T;
# - agent.extras.n_steps 3, task.step_turn_obs, task.w_overload 0: as the position task's;
# - experiment=flyable's levers on the actor (conf/experiment/flyable.yaml): a mirror-symmetric actor, CAPS's
#   temporal term at 0.3, the pull on the actor's preactivation beyond abs(z) = 3, a price on time of 1e-3 a
#   decision. Without them seed 1 went bang-bang (the command 33-35 g/s from 170k, validation flights 1.13-1.53x
#   the optimum) and seed 0 (60k) never passed 100% at all; with them the first validation pass at 99.5% or more
#   with a calm command came at 10-15k on seeds 0-2 (0.3-0.4 g/s);
# - the stop: a validation pass at >= 99.5% success, flights within 1.10x the optimum on average, a command of at
#   most 1 g/s; of the passes at >= 99.5% (train.tie_scores_from) best.pt keeps a calm one, the shortest. A
#   longer budget did not pay: with no stop, the validation flights of seeds 0 and 1 reached 1.09x and 1.06x at
#   35-65k, then grew to 1.2-1.8x by 65-90k with a busier command; a stop at 1.05x was met by none of them;
# - train.total_steps 100000: an attempt that has met no stop by then keeps its best pass.
defaults:
  - /preset/best
agent:
  gamma: 0.998
  extras:
    smooth_temporal: 0.3
    n_steps: 3
    symmetric_actor: true
    preactivation_l2: 1.0e-3
    preactivation_bound: 3.0
task:
  step_turn_obs: true
  w_overload: 0.0
  time_cost: 1.0e-3
train:
  total_steps: 100000
  stop_at_success: 0.995
  stop_at_time_ratio: 1.10
  max_command_rate: 1.0
  tie_scores_from: 0.995
  prefer_shorter_flights: true
