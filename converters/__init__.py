"""Source-format converters, one package per format: OXE RLDS, AgiBot World, Franka logs."""
