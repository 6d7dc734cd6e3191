"""Whole-graph tests.

The ROS fixtures (``ros_domain``: a unique ROS_DOMAIN_ID per run with LOCALHOST discovery;
``start_node``: start installed executables that are always stopped; cleanup of leaked
/dev/shm/fastrtps_* at session end) live in ``positioner_bringup.pytest_plugin``, loaded by
the repo's root conftest.py so that ``src/*/test`` gets them too. Put fixtures that only
whole-graph tests need here.
"""
