"""``python -m warehouse_marl.reporting DIR... [--out OUT]``: the same as ``warehouse-marl-report``."""

from warehouse_marl.reporting.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
