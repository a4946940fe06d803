"""skrl agents of this package."""
