"""Bundled USD stages (data only): manipulators, objects and example scenes."""
