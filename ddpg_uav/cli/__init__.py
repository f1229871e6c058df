"""Every command of the package: one module per command line, sharing cli.common for run lookup and exits."""
