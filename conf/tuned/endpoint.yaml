# @package _global_
# `make train TASK=endpoint` with nothing else: experiment=best (the position task's tuned settings, every choice
# explained in conf/preset/best.yaml) and these changes for this task (docs/endpoint.md, "Results", every run in
# bench/amd-epyc-avx2/endpoint_potential.json):
# - agent.gamma 0.998 (the shaping discount follows): an 80 s flight is 800 decisions, and the success bonus of a
#   long flight fades as gamma^T. With the heading_fade potential then the default: best.pt 96.0 / 92.3 / 87.7% of
#   the test starts on seeds 0 / 1 / 2, against 79.4% (seed 0) at 0.99, 84.2% at 0.995 and 62.5% at 0.999.
# - agent.hidden_sizes [128, 128] and agent.actor_lr 3e-4, train.total_steps 400000: on the five seeds, best.pt
#   99.7 / 100 / 99.8 / 100 / 100% at 1.19x the optimum on average, every seed better on both counts than the
#   [64, 64], actor lr 1e-3, 200k settings before (90.4 / 99.2 / 98.4 / 99.7 / 84.6% at 1.37x); each update costs
#   about twice as much. Width alone lost a seed entirely, the lower actor rate alone helped two seeds of five.
#   400k was the budget at which every seed's validation reached 100% (and stopped the run: 120k-335k); at 300k
#   two seeds had not (and their best.pt held 98.6 / 99.8%), at 200k four.
# - task.step_turn_obs true and train.total_steps 600000 (since 2026-12-20; docs/endpoint.md, "Results";
#   bench/amd-epyc-avx2/endpoint_probes.json and bench/amd-epyc-zen5/endpoint_step_turn.json): the bearing and the
#   heading error again in units of one decision's full-rate turn. On the five seeds best.pt 100 / 99.8 / 100 /
#   100 / 99.9% at 1.144x the optimum on average (1.189x before), shorter flights on four seeds of five; seeds 2
#   and 4 reach their 100% validation pass only at 455k and 405k, hence the budget. The command is busier (12-19
#   g/s against 7-16).
# - agent.extras.n_steps 3 (since 2026-12-20; docs/endpoint.md, "n-step returns";
#   bench/amd-epyc-zen5/endpoint_n_steps.json): eq. (18)'s target sums three rewards and bootstraps three decisions on. On the five seeds best.pt 100% each
#   after 100-150k transitions (265-455k before), rolling training success 95% within 10 minutes on every seed
#   (two of five before), at 1.166x the optimum on average (1.144x before).
# - task.time_cost 0.002, train.prefer_shorter_flights true, no stop and train.total_steps 300000 (since
#   2026-12-21; docs/endpoint.md, "A price on time"; bench/amd-epyc-zen5/endpoint_time_cost.json): every decision
#   pays -0.002 outside the potential (a price on time that keeps the sparse problem's optimum), and of the
#   validation passes that score 100% best.pt keeps the one with the shortest validation flights. On the five
#   seeds best.pt 100% each at 1.060x the optimum on average (1.166x before), rolling training success 95% within
#   7 minutes on every seed; a run trains 300k transitions (15-17 minutes here, 4-10 before).
# The shaping potential is the env's default, task.potential=approach_path.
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
