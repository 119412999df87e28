"""Converter for agibot sources: not implemented yet (see `lola-data convert agibot --help`)."""
