"""The interactive tutorials (installed as `dgmc_drake.tutorials`): jupytext percent scripts
``NN_name.py`` that open Meshcat with sliders and buttons. Run one with ``dgmc tutorial NAME``, as
``python tutorials/NN_name.py``, or in Jupyter through jupytext; ``DGMC_TUTORIAL_SHORT=1`` makes it a
short run that exits by itself (the tests' switch). ``data/`` holds the stored solutions tutorial 4's
short run starts from (`make_data` regenerates them)."""
