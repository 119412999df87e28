"""Converter for oxe sources: not implemented yet (see `lola-data convert oxe --help`)."""
