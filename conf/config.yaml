# ddpg-uav: the composed run config. Values live in the dataclass schemas (ddpg_uav/config.py); this file
# only picks the groups and says where runs go. `_self_` comes first, so a group or an experiment preset
# overrides anything set here.
defaults:
  - _self_
  - config_schema
  - task: position
  - agent: ddpg
  - tuned: ${task}
  - experiment: null

hydra:
  run:
    dir: ${eval.outputs_root}/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${eval.outputs_root}/multirun/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
