"""Vehicle models (thesis Chapter 4): quarter car, full car, discretisation, reference."""
