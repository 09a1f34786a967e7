"""Experiments built on the library: Section 5.3, kinematic walk reports, reproduce, demo."""
