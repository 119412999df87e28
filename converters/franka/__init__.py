"""Converter for franka sources: not implemented yet (see `lola-data convert franka --help`)."""
