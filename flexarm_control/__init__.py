"""flexarm_control package."""
