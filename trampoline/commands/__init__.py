"""One module per `trampoline` sub-command; each exposes ``register(subparsers)``."""
