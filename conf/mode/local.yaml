# One network and one memory per UAV, each trained on its own UAV's transitions only.
name: local
