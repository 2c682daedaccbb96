# One network shared by all UAVs (memories: see fidelity.global_memory).
name: global
