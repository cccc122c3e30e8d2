"""Sub-command groups of the `agent` CLI; each module exposes register(subparsers)."""
