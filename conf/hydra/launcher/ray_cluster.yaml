# Ray (pip install -e '.[ray]'): every job of the sweep becomes a Ray task with one CPU.
#   ray start --head                        # on the head node; `ray start --address=HEAD:6379` on the others
#   python -m uavswarm.train -m +sweep=paper hydra/launcher=ray_cluster
# The driver (the command above) runs on a node of the cluster, with the repository at the same
# path on every node (a shared filesystem): the jobs write their results there.
defaults:
  - ray
  - _self_
ray:
  init:
    # null: the cluster in $RAY_ADDRESS, else the one last started on this machine, else a new
    # local one sized to this machine's cores
    address: null
    # Ray's own default; the launcher's 75 MB default is refused by a cluster that is already running
    object_store_memory: null
  remote:
    num_cpus: 1     # one job per core: each job trains its seeds in one single-threaded process
