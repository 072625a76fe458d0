"""Semi-active suspension controllers (thesis Chapters 6-7): classical laws and NMPC."""
