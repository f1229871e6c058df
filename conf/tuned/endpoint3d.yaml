# @package _global_
# `make train TASK=endpoint3d` with nothing else: a starting point, NOT yet tuned on this task (issue 47; no seed
# has been trained to the end with it). These are the endpoint task's tuned settings (conf/tuned/endpoint.yaml,
# every choice explained there) over experiment=best (conf/preset/best.yaml): agent.gamma 0.998 (the shaping
# discount follows; the reference flights take 29 s median, 51 s at most, docs/climb.md), [128, 128] networks at
# actor lr 3e-4, three-step targets and best.pt the 100% validation pass with the shortest flights, 300k
# transitions with no stop. Two of the endpoint task's keys the 3-D tasks do not have, so they are left out:
# task.step_turn_obs and the price on time, task.time_cost. The shaping potential is the env's own
# (max(L_h, abs(y_T - y) / sin(theta_max)), docs/climb.md).
# - train.eval_episodes 200 (the preset's 1000): each validation start's reference is an optimal-control solve
#   (0.3-1.5 s a start, on every CPU: ddpg_uav/reference/climb_times.py), so 1000 would spend 5-15 minutes of each
#   run solving; the test report keeps its 1000 starts.
defaults:
  - /preset/best
agent:
  gamma: 0.998
  hidden_sizes: [128, 128]
  actor_lr: 3.0e-4
  extras:
    n_steps: 3
train:
  eval_episodes: 200
  stop_at_success: null
  prefer_shorter_flights: true
  total_steps: 300000
