"""Adapters between equitac_sdk and third-party policies and sensors.

This folder is installed as `equitac_sdk.adapters` (see pyproject.toml), so the
SDK never puts a generic top-level `adapters` module into site-packages.
"""
