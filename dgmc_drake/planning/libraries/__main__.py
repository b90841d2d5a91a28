"""``python -m dgmc_drake.planning.libraries [NAME ...]``: rebuild the shipped primitive libraries."""

from dgmc_drake.planning.libraries import main

main()
