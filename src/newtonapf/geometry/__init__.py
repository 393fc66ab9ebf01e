"""Exact distances between link capsules, obstacles and other links."""
