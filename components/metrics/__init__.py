"""Ride metrics: thesis KPIs (Eqs. 6.1-6.2), energy (Eq. 8.2), ISO 2631-1."""
