"""Meshcat views and plots. Programs and tutorials import this; the library never does."""
