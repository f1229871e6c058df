# @package _global_
# The project's tuned settings (README, "Results"), selected by `experiment=best` and built on by conf/tuned/:
# what changed from the package defaults and why.
# - actor_lr 1e-3 (from Lillicrap's 1e-4): the shaped reward's per-step signal is small (~1e-3); with 1e-4 the
#   position task had not left 0% success after 35k transitions, with 1e-3 it reached 92% test success at 40k.
# - [64, 64] nets: the policy is a smooth function of 1-3 inputs; [256, 256] costs ~3x per update for nothing.
# - Gaussian exploration sigma 0.1 (instead of OU): measured side by side at 40k transitions, 92% vs 88%.
# - 4 envs side by side, one update per transition (Table 1's ratio), 1000 random warm-up transitions.
# - 200k transitions (position; attitude needs 30k): the two seeds whose best validation score at 100k was
#   97-98% found a 99.9-100% checkpoint at 125-130k.
# - every transition stored with its left-right mirror image (train.mirror_transitions): see README "Results".
# - checkpoints/best.pt chosen on 1000 validation starts every 5000 transitions (a vector env evaluates them in
#   about a second): with 100, a 100% validation score still meant 94-100% on the test starts.
agent:
  hidden_sizes: [64, 64]
  actor_lr: 1.0e-3
  critic_lr: 1.0e-3
  noise: gaussian
  noise_sigma: 0.1
  gamma: 0.99  # as make reproduce ran it (make train TASK=position takes 0.999: conf/tuned/position.yaml)
train:
  num_envs: 4
  learning_starts: 1000
  total_steps: 200000
  eval_every: 5000
  eval_episodes: 1000
  mirror_transitions: true
  stop_at_success: null  # the whole budget (make train TASK=position alone stops early: conf/tuned/position.yaml)
