"""Damper model identification from test data (thesis Section 3.4, Appendix A)."""
