# The extras of python -m src.correct and python -m src.calibrate (src/utils/utils.py:extras):
# a console a person reads.

defaults:
  - default
  - _self_

# the composed config goes to the run folder (.hydra/config.yaml), not the console;
# extras.print_config=true prints it as a tree too (and saves it as config_tree.log there)
print_config: false
