# @package _global_
# `make train TASK=intercept` with nothing else: a starting point, NOT yet tuned on this task (issue 48; no seed
# has been trained to the end with it). It is the position task's tuned settings (conf/tuned/position.yaml, every
# choice explained there) over experiment=best (conf/preset/best.yaml), adapted:
# - agent.gamma 0.998 (the shaping discount follows), as the endpoint task's: the guidance laws' flights take
#   25-100 s (docs/intercept.md), 250-1000 decisions, and the success bonus fades as gamma^T;
# - agent.extras.smooth_temporal 0.05, agent.extras.n_steps 3, task.step_turn_obs, task.w_overload 0: as the
#   position task's (a calm command, three-step targets, the bearing and aspect also in turn steps);
# - the stop: a validation pass at 100% success with a calm command (train.max_command_rate 1.0 per second);
#   no train.stop_at_time_ratio, since only the straight and turning targets have an optimum to measure against
#   (ddpg_uav/tasks.py, Task.min_time); of the 100% passes best.pt keeps the calm shortest;
# - train.total_steps 300000, no restart rule (nothing is measured yet to set its threshold by).
defaults:
  - /preset/best
agent:
  gamma: 0.998
  extras:
    smooth_temporal: 0.05
    n_steps: 3
task:
  step_turn_obs: true
  w_overload: 0.0
train:
  total_steps: 300000
  stop_at_success: 1.0
  max_command_rate: 1.0
  prefer_shorter_flights: true
