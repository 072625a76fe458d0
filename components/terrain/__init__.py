"""Tyre-soil interaction on soft soil (thesis Chapter 5): soils, sinkage, P-LUT, slope."""
