"""Coil driver and sensor DAQ interface of the positioner (hardware and simulated backends)."""
