"""``python -m ripf_nav.cli ...``: the same as the ``ripf-nav`` console script."""

from ripf_nav.cli.main import console_main

console_main()
