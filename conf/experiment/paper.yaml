# @package _global_
# Section 4 as printed: M = 1000 episodes of at most T = 500 decisions (0.1 s each), one env, one update
# per transition, no warm-up (Table 1).
train:
  max_episodes: 1000
  total_steps: 500000
  num_envs: 1
  updates_per_step: null
  learning_starts: 0
