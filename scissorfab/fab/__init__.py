"""The fabrication layer: solids, clearance, STL/3MF/STEP, DXF, BOM. Depends on the core."""
