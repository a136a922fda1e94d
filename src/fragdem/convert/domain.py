"""Translators of the set-up commands: ``units``, ``atom_style``, ``boundary``, ``region``,
``create_box``, ``timestep``, ``neighbor``, ``atom_modify`` and ``fix gravity``."""
from __future__ import annotations

import math

from . import lattice
from .deck import Command, DeckError
from .state import Conversion, number

AXES = "xyz"


def units(conversion: Conversion, command: Command):
    if command.words[1:] != ("si",):
        raise DeckError(f"{command.where}: units {' '.join(command.words[1:])}: fragdem "
                        "works in SI units; only 'units si' decks are converted")


def atom_style(conversion: Conversion, command: Command):
    if len(command.words) < 2 or command.words[1] not in ("granular", "sphere"):
        raise DeckError(f"{command.where}: atom_style {' '.join(command.words[1:])}: fragdem "
                        "simulates spheres; only atom_style granular (or sphere) is converted")


def boundary(conversion: Conversion, command: Command):
    words = command.words[1:]
    if len(words) != 3 or any(not word or any(c not in "pfsm" for c in word) for word in words):
        raise DeckError(f"{command.where}: boundary needs three styles of p, f, s, m: "
                        f"{command.text!r}")
    conversion.boundary = tuple(words)
    shrunk = [AXES[axis] for axis, word in enumerate(words) if any(c in "sm" for c in word)]
    if shrunk:
        conversion.note(command, f"shrink-wrapped faces along {', '.join(shrunk)} (s, m): "
                        "LIGGGHTS grows its box to keep every particle; the case's [domain] is "
                        "the create_box box, and a particle that leaves it is removed (counted "
                        "in removed_mass)", "approximated")


def region(conversion: Conversion, command: Command):
    words = command.words
    if len(words) < 3:
        raise DeckError(f"{command.where}: region needs an ID and a style: {command.text!r}")
    region_id, style = words[1], words[2]
    values, options = words[3:], {}
    known = {"block": 6, "cylinder": 6}
    if style == "mesh/tet":
        lattice.tet_mesh_region(conversion, command, region_id, values)
        return
    if style not in known:
        conversion.regions[region_id] = {"unsupported": style, "line": command.line}
        return
    count = known[style]
    if len(values) < count:
        raise DeckError(f"{command.where}: region {style} needs {count} values: "
                        f"{command.text!r}")
    arguments = values[:count]
    rest = list(values[count:])
    while rest:
        key = rest.pop(0)
        value = rest.pop(0) if rest else ""
        options[key] = value
    for key, value in options.items():
        if key == "units" and value in ("box", "lattice"):
            continue   # (no lattice command in a granular deck: lattice units are box units)
        if key == "side" and value == "in":
            continue
        conversion.regions[region_id] = {"unsupported": f"{style} with {key} {value}",
                                         "line": command.line}
        return
    if style == "block":
        bounds = [_bound(conversion, word, command, axis // 2, axis % 2)
                  for axis, word in enumerate(arguments)]
        lower, upper = bounds[0::2], bounds[1::2]
        conversion.regions[region_id] = {"type": "box", "lower": lower, "upper": upper}
    else:
        dim, c1, c2, radius, low, high = arguments
        if dim not in AXES:
            raise DeckError(f"{command.where}: region cylinder axis {dim!r} must be x, y or z")
        axis = AXES.index(dim)
        others = [index for index in range(3) if index != axis]
        centre = [0.0, 0.0, 0.0]
        centre[others[0]] = number(conversion, c1, command, "region cylinder c1")
        centre[others[1]] = number(conversion, c2, command, "region cylinder c2")
        low_value = _bound(conversion, low, command, axis, 0)
        high_value = _bound(conversion, high, command, axis, 1)
        centre[axis] = low_value
        conversion.regions[region_id] = {
            "type": "cylinder", "base_center": centre, "axis": dim,
            "radius": number(conversion, radius, command, "region cylinder radius"),
            "height": high_value - low_value}


def _bound(conversion, word, command, axis, upper):
    """A region bound: a number, or INF/EDGE (the box face)."""
    if word in ("INF", "EDGE", "-INF"):
        if conversion.domain is None:
            raise DeckError(f"{command.where}: region bound {word} needs the box (create_box "
                            "before it)")
        conversion.note(command, f"region bound {word}: the face of the box is used",
                        "approximated")
        return conversion.domain["upper" if upper else "lower"][axis]
    return number(conversion, word, command, "region bound")


def create_box(conversion: Conversion, command: Command):
    words = command.words
    if len(words) < 3:
        raise DeckError(f"{command.where}: create_box needs N and a region: {command.text!r}")
    conversion.type_count = int(number(conversion, words[1], command, "create_box N"))
    found = conversion.regions.get(words[2])
    if found is None or found.get("type") != "box":
        raise DeckError(f"{command.where}: create_box region {words[2]!r} must be a block "
                        "region defined before it")
    conversion.domain = {"lower": list(found["lower"]), "upper": list(found["upper"])}
    if len(words) > 3:
        conversion.note(command, f"create_box options {' '.join(words[3:])}: not needed",
                        "ignored")


def timestep(conversion: Conversion, command: Command):
    value = number(conversion, command.words[1], command, "timestep")
    if conversion.timestep is not None and conversion.step > 0 and value != conversion.timestep:
        conversion.note(command, f"changes the time step to {value:g} s at step "
                        f"{conversion.step}: a case has one time step, the first "
                        f"({conversion.timestep:g} s) is kept")
        return
    conversion.timestep = value
    conversion.timestep_line = command.line
    conversion.variables.thermo["dt"] = value


def neighbor(conversion: Conversion, command: Command):
    conversion.skin = number(conversion, command.words[1], command, "neighbor skin")


def atom_modify(conversion: Conversion, command: Command):
    words = list(command.words[1:])
    while words:
        key = words.pop(0)
        if key == "sort" and len(words) >= 2:
            conversion.sort_every = int(number(conversion, words.pop(0), command, "sort N"))
            words.pop(0)
        elif key in ("map", "first", "id") and words:
            words.pop(0)
        else:
            conversion.note(command, f"atom_modify {key}: no counterpart", "ignored")
            return


def gravity(conversion: Conversion, command: Command):
    words = command.words
    if len(words) < 9 or words[5] != "vector":
        conversion.note(command, "gravity other than 'MAGNITUDE vector X Y Z' is not translated;"
                        " the case has no gravity")
        return
    magnitude = number(conversion, words[4], command, "gravity magnitude")
    direction = [number(conversion, word, command, "gravity vector") for word in words[6:9]]
    length = math.sqrt(sum(c * c for c in direction))
    if not length > 0.0:
        raise DeckError(f"{command.where}: gravity vector {words[6:9]} must be non-zero")
    # LIGGGHTS fix gravity: g = magnitude x the unit vector
    conversion.gravity = [magnitude * c / length + 0.0 for c in direction]
