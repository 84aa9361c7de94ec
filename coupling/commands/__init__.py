"""Sub-commands of ``gearsig``; each module has ``register(subparsers)``."""
