"""3D printing: plates, meshes (STL, 3MF), STEP, slicing, the calibration coupon."""
