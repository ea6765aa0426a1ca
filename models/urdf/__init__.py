"""The URDFs of the paper's robots, shipped with the package as ``dlcc_pin.models``.

This folder is package data (see ``pyproject.toml``): ``load_robot("sixr")`` finds the files
here in an editable install and inside the wheel alike.
"""
