"""Trajectories: SO(3) helpers, orientation splines, baselines, positions, poses, time scalings and
time allocation. Needs only numpy and scipy (and the compiled kernels of :mod:`planner._kernels`)."""
