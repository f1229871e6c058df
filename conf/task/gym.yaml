# Any Gymnasium env with Box observation and action spaces: task=gym task.env_id=Pendulum-v1
defaults:
  - gym_schema
  - _self_
