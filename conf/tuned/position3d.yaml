# @package _global_
# `make train TASK=position3d` with nothing else: a starting point, NOT yet tuned on this task (issue 47; no seed
# has been trained to the end with it). It is the position task's tuned settings (conf/tuned/position.yaml, every
# choice explained there) over experiment=best (conf/preset/best.yaml), adapted:
# - agent.gamma 0.999 (the shaping discount follows), agent.extras.smooth_temporal 0.05, agent.extras.n_steps 3,
#   task.w_overload 0: as the position task's (the reference flights take 26 s median, 40 s at most,
#   docs/climb.md); no task.step_turn_obs, which the 3-D tasks do not have;
# - the stop: a validation pass at 100% success, a calm command (train.max_command_rate 1.0 per second, here on
#   the busier of the lateral N_a and the vertical N_v: ddpg_uav/evaluation/episodes.py) and flights within 1.03x
#   the optimal-control reference (train.stop_at_time_ratio; Task.min_time in ddpg_uav/tasks.py); of the 100%
#   passes best.pt keeps the calm shortest;
# - train.total_steps 300000, no restart rule (its 30k threshold was measured on the planar task).
# - train.eval_episodes 200 (the preset's 1000): each validation start's reference is an optimal-control solve
#   (0.3-1.5 s a start, on every CPU: ddpg_uav/reference/climb_times.py), so 1000 would spend 5-15 minutes of each
#   run solving; the test report keeps its 1000 starts.
defaults:
  - /preset/best
agent:
  gamma: 0.999
  extras:
    smooth_temporal: 0.05
    n_steps: 3
task:
  w_overload: 0.0
train:
  eval_episodes: 200
  total_steps: 300000
  stop_at_success: 1.0
  stop_at_time_ratio: 1.03
  max_command_rate: 1.0
  prefer_shorter_flights: true
