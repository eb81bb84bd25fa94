"""Analyses along paths and over regions: trajectories, default paths of the built-ins,
time-optimal retiming, the independent verification, workspace and capability maps.
"""
