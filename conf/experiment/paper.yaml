# @package _global_
# Section 4 and Table 1 as printed, and what we read into them, set explicitly so that no per-task default
# (conf/tuned/) leaks in: M = 1000 episodes of at most T = 500 decisions (0.1 s each), one env, one sampled
# update per transition, no warm-up, OU exploration re-initialised per episode (Table 1), and for what the
# paper leaves open the settings of Lillicrap et al. (2015), the DDPG paper it follows: [256, 256] ReLU nets,
# Adam with actor 1e-4 / critic 1e-3, final layers U(+-3e-3), no mirroring. docs/paper.md has each choice.
defaults:
  - override /tuned: none  # nothing of conf/tuned/ leaks in, the task keys included
agent:
  hidden_sizes: [256, 256]
  activation: relu
  batch_norm: false
  action_input: first
  final_layer_init: 3.0e-3
  batch_size: 256
  buffer_size: 1000000
  gamma: 0.99
  tau: 0.005
  actor_lr: 1.0e-4
  critic_lr: 1.0e-3
  weight_decay: 0.0
  max_grad_norm: null
  noise: ou
  noise_sigma: 0.2
  noise_theta: 0.15
  noise_mu: 0.0
  noise_dt: null
train:
  max_episodes: 1000
  total_steps: 500000
  num_envs: 1
  updates_per_step: null
  learning_starts: 0
  mirror_transitions: false
  stop_at_success: null
  eval_every: 10000
  eval_episodes: 100
