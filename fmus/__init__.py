"""Thin pythonfmu ``Fmi2Slave`` wrappers, one per subsystem, over ``components/``."""
