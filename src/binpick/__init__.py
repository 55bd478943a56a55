"""binpick: simulated robotic bin picking and clutter clearing on Drake."""

__version__ = "0.1.0"
