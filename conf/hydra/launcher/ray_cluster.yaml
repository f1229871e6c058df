# hydra/launcher=ray_cluster: the sweep's jobs as Ray tasks on an existing Ray cluster (the `cluster` extra).
# The stock `ray` launcher config of hydra-ray-launcher, with two fixes for Ray 2.x:
# - init.object_store_memory: null. The plugin otherwise sets 75 MiB, which Ray 2.x refuses when it connects to an
#   existing cluster ("When connecting to an existing cluster, object_store_memory must not be provided").
# - init.address from $RAY_ADDRESS (host:port of the head; "auto": the cluster started on this machine).
# Jobs write where the driver says, resolved on the worker: pass an absolute hydra.sweep.dir on a filesystem every
# node shares (`make sweep LAUNCHER=ray_cluster` does).
defaults:
  - ray

ray:
  init:
    address: ${oc.env:RAY_ADDRESS,auto}
    object_store_memory: null
  remote:
    num_cpus: 1  # one training per CPU; set it to the train.torch_threads you give each job
