# ddpg_uav.cli.evaluate: the same groups as training; writes only into the eval output dir (no .hydra, no log file).
defaults:
  - _self_
  - config_schema
  - task: position
  - agent: ddpg
  - override hydra/job_logging: stdout

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
