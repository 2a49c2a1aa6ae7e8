"""The urban traffic simulator behind `training/make_urban_data.py` (URBAN_DATA.md)."""
