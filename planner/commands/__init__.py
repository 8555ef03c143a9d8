"""Command modules of ``python -m planner``; each exposes ``register(subparsers)``."""
