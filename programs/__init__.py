"""Ready-posed problems, one module each; the `dgmc` command lists and runs them (see dgmc_drake.cli)."""
