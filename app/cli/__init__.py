"""The ``calib-lab`` command and its subcommands, one module each (thin: parse, call calib/,
print)."""
