"""The procedural apartment: layout, furniture, objects."""
