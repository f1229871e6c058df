# @package _global_
# experiment=best: our tuned preset as the results table (make reproduce) ran it, every choice explained in
# conf/preset/best.yaml. A preset replaces the per-task defaults of conf/tuned/ (which build on the same
# settings), so that `experiment=best` composes the same config whatever the task's tuned file adds.
defaults:
  - /preset/best
  - override /tuned: none
