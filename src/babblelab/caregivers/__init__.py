"""Simulated caregivers: models of the human who hands the robot objects."""

from babblelab.caregivers.base import BatchCaregiver, Caregiver, PerSessionCaregivers, View
from babblelab.caregivers.builtin import BUILTIN
from babblelab.caregivers.loader import load_caregiver

__all__ = ["BUILTIN", "BatchCaregiver", "Caregiver", "PerSessionCaregivers", "View", "load_caregiver"]
