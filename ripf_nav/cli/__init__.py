"""``ripf-nav``: one entry point (:mod:`ripf_nav.cli.main`), one module per subcommand."""
