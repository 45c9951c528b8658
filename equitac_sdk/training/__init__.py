"""Training and export (torch, escnn). Never imported by the runtime path."""
