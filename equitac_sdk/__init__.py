"""equitac-sdk: tactile-equivariant residual rotation correction.

The stable surface is what this module exports; everything else is internal.
Importing it never imports torch or escnn.
"""
__version__ = "0.1.0"
