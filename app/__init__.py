"""Calib Lab's front ends: the ``calib-lab`` command line and the viser browser lab."""
