"""Bring-up of the positioner graph.

The positioner CLI, configs, launch files, the process harness and the bag tools.
"""
