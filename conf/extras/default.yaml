# Small conveniences applied before a task starts (src/utils/utils.py:extras).

# silence Python warnings
ignore_warnings: false

# print the composed config as a tree (and save it as config_tree.log in the run folder)
print_config: true
