# @package _global_
# `make train TASK=tail_entry` with nothing else: a starting point, NOT yet tuned on this task (issue 48; no seed
# has been trained to the end with it). The six o'clock asks for a point and a heading at once, as the endpoint
# task does, so these are the endpoint task's tuned settings (conf/tuned/endpoint.yaml, every choice explained
# there) over experiment=best (conf/preset/best.yaml): agent.gamma 0.998 (the shaping discount follows),
# [128, 128] networks at actor lr 3e-4, three-step targets, the angles also in turn steps, a price on time
# (task.time_cost 0.002) and best.pt the 100% validation pass with the shortest flights, 300k transitions with
# no stop. The tail entry's shaping potential is the env's own (R + R_turn (abs(delta) + abs(A)), docs/intercept.md).
defaults:
  - /preset/best
agent:
  gamma: 0.998
  hidden_sizes: [128, 128]
  actor_lr: 3.0e-4
  extras:
    n_steps: 3
task:
  step_turn_obs: true
  time_cost: 0.002
train:
  stop_at_success: null
  prefer_shorter_flights: true
  total_steps: 300000
