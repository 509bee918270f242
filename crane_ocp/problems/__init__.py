"""Ready-made problems: Hong's acceleration, rest-to-rest transfers, the 3D crane."""
