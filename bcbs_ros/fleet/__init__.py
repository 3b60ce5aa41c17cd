"""The planner's logic without ROS: what the ``planner`` node decides, as plain Python.

One concept per module, each tested without a ROS graph; the node
(:mod:`bcbs_ros.ros.planner`) wires them to topics, timers and its worker thread.
:class:`.state.PlannerState` holds the one lock they are used under; the others do not lock.

- :mod:`.state`: everything the node's executor and worker share, under one lock.
- :mod:`.acceptance`: which plan each follower says it holds, flies or refused.
- :mod:`.requests`: the request queue (at most one waiting, the latest wins) and epochs.
- :mod:`.freshness`: whether a UAV's odometry is fresh enough to plan from.
- :mod:`.history`: the plans published, and which one each UAV flies.
- :mod:`.prediction`: each UAV's state at the epoch, and the solver's warm start.
- :mod:`.goals`: the request for the whole fleet (named, kept, left out, refused).
- :mod:`.rejoin`: the replan after a follower refused the newest plan.
- :mod:`.repeats`: sending the newest plan again until every reader acknowledged it.
- :mod:`.planning`: one request from trigger to plan (or to the answer why not).
- :mod:`.solver_process`: the solve in a persistent child process (hard deadline, restart).
- :mod:`.answers`: the texts and key-values of the planner's ``/diagnostics`` answers.

Imports :mod:`bcbs_ros.core` and numpy only.
"""
