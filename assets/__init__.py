"""Footwear asset pipeline: parametric shoes merged with the G1 foot, mass/inertia, STL/URDF/MJCF/USD."""
