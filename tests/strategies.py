"""Hypothesis strategies at physical scale, shared by every property test.

Coordinates are drawn in metres from sensible ranges, vertex angles in whole
degrees.  Each backend's strategies live in their own section below.
"""
