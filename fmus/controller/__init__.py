"""The controllers: one folder each (its entry, its C file, its derivation), found by the registry.

``from fmus.controller import CONTROLLERS`` gives every controller of the project, in
the order of the tables (:mod:`.registry`); :mod:`.blocks` has the building blocks of
their variables, :mod:`.backstepping` what the backstepping designs share.
"""
from pathlib import Path

from .registry import CONTROLLERS, Controller, Tunable, controller, discover, register, unregister

__all__ = ["CONTROLLERS", "Controller", "Tunable", "controller", "discover", "register", "unregister"]

discover(Path(__file__).parent, __name__)
