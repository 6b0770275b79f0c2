"""Force elements written every physics step: tires, dampers, drive (the force kernel)."""
