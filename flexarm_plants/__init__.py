"""flexarm_plants package."""
