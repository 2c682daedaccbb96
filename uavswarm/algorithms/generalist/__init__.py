"""Beyond the paper: one coverage policy for every map (``python -m uavswarm.generalist``).

A deep Q-network over an egocentric window of distance-field planes
(:mod:`uavswarm.task.turns`), trained with TorchRL's DQN pieces across randomly generated maps
(:mod:`uavswarm.task.generator`) that are never the benchmark suite's
(:mod:`uavswarm.task.suite`), and used by ``planner=policy`` to plan maps it has never seen.
Modules: ``config`` (the settings), ``net`` (the network), ``maps`` (the training maps),
``trainer`` (the DQN loop), ``tuning`` (fine-tuning on one map by search and imitation),
``expert`` (expert iteration over random maps, ``method=expert``), ``policy`` (loading a
checkpoint, flying it and searching with it), ``flight`` (flights without the environment,
for speed), ``paths`` (a map's path lengths and longest path) and ``endgame`` (the search's
exact finish).

It is not a learner of the per-case experiment loop (:mod:`uavswarm.rl.experiment`): it trains
across maps rather than on one case, so it has no ``KIND`` and the registry passes it by.
"""
