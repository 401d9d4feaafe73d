"""Figures and report writers.  Plotting takes the data objects; it never computes models."""
