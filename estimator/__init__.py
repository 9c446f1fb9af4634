"""The I3D-FCE estimator: pure image and signal code, from a fisheye frame to 3-D foot contacts."""
