# SLURM through submitit (pip install -e '.[slurm]'): every job of the sweep becomes one task of
# a SLURM job array, one core each (the job trains its seeds in one single-threaded process).
#   python -m uavswarm.train -m +sweep=paper hydra/launcher=slurm hydra.launcher.partition=NAME
# Run it from a login node with the repository on a shared filesystem; the driver waits for the
# array and then exits. Resubmitting the same command skips the jobs that wrote results.json.
# Every key of hydra-submitit-launcher's submitit_slurm works here (account, qos, setup, ...).
defaults:
  - submitit_slurm
  - _self_
timeout_min: 240          # the longest paper jobs (9x9, 3 UAVs) take 25-45 min on one core
cpus_per_task: 1
mem_gb: 4                 # a job peaks at about 0.5 GB
tasks_per_node: 1
nodes: 1
array_parallelism: 50     # the whole paper grid at once
partition: null           # your cluster's CPU partition
