"""Demonstrations: the per-episode file format shared by the scripted expert and the human recorder."""
