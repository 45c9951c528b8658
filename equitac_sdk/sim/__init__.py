"""Simulated tactile frames: object height maps rendered with Taxim."""
