"""File formats at the edge of the package: structure files, design files, atomic writes."""
