"""dgmc_drake: discrete geometric motion control of autonomous vehicles, on Drake."""

__version__ = "0.1.0"
