"""Batch simulation of studies with model caregivers, and power analysis."""
