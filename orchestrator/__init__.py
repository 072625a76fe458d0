"""A generic FMI 2.0 co-simulation master (speaks FMI only; never imports ``components``)."""
