"""Scenarios and what they are made of: the scenario file, ground motions (records, readers, random
motions), motion sets, the strict-TOML checker of every spec file."""
