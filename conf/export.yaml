# ddpg_uav.cli.export: writes only into the export dir (no .hydra, no log file).
defaults:
  - _self_
  - export_schema
  - task: position
  - override hydra/job_logging: stdout

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
