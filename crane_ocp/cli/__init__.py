"""Command-line interface ``crane-ocp``: one module per subcommand, each with
``register(subparsers)`` that adds its parser and sets ``func`` to its handler."""
