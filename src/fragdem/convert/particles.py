"""Translators of the particles: ``fix particletemplate/sphere``,
``fix particledistribution/discrete``, ``fix insert/pack``, ``fix insert/stream``,
``fix insert/rate/region`` and ``read_data``.

A template has one atom type, a constant density and a constant radius (the only styles
LIGGGHTS 3.8 has); a discrete distribution weighs its templates by mass
(``particledistribution/discrete`` and ``/massbased``) or by number (``/numberbased``). The
insertion fixes are recorded with their keywords and the step they start at; the case entries
are made in :mod:`fragdem.convert.assemble`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import domain
from .deck import Command, DeckError
from .state import Conversion, Fix, number

#: keywords of the insertion fixes and the number of values each takes
INSERT_KEYWORDS = {
    "seed": 1, "distributiontemplate": 1, "maxattempt": 1, "insert_every": 1,
    "overlapcheck": 1, "all_in": 1, "region": 1, "particles_in_region": 1,
    "volumefraction_region": 1, "mass_in_region": 1, "ntry_mc": 1, "nparticles": 1, "mass": 1,
    "massrate": 1, "particlerate": 1, "insertion_face": 1, "extrude_length": 1, "start": 1,
    "duration": 1, "parallel": 1, "check_dist_from_subdomain_border": 1, "random_distribute": 1,
    "verbose": 1,
}
#: keywords that change nothing in fragdem (MPI layout, messages, the RNG's tries)
NO_EFFECT = ("parallel", "check_dist_from_subdomain_border", "verbose", "ntry_mc")


def template(conversion: Conversion, command: Command):
    words = list(command.words[5:])
    data = {"type": 1, "density": None, "radius": None}
    while words:
        key = words.pop(0)
        if key == "atom_type":
            data["type"] = int(number(conversion, words.pop(0), command, "atom_type"))
        elif key in ("density", "radius"):
            style = words.pop(0) if words else ""
            if style != "constant":
                raise DeckError(f"{command.where}: {key} {style}: LIGGGHTS 3.8 templates have "
                                "the style constant only (LIGGGHTS 3.8 refuses the others as "
                                "well: 'invalid radius random style', measured)")
            data[key] = number(conversion, words.pop(0), command, key)
        elif key == "volume_limit":
            words.pop(0)
        elif key == "relative" and words and words[0] == "no":
            words.pop(0)
        else:
            conversion.note(command, f"template keyword {key} is not translated")
            break
    if data["density"] is None or data["radius"] is None:
        raise DeckError(f"{command.where}: particletemplate/sphere needs density and radius")
    conversion.type_densities.setdefault(data["type"], set()).add(data["density"])
    fix = Fix(command.words[1], command.style(), command, conversion.step, data=data)
    conversion.fixes[fix.id] = fix


def distribution(conversion: Conversion, command: Command):
    words = command.words
    count = int(number(conversion, words[5], command, "ntemp"))
    pairs = words[6:6 + 2 * count]
    if len(pairs) != 2 * count:
        raise DeckError(f"{command.where}: {count} templates need {count} ID/weight pairs")
    templates = []
    for index in range(count):
        found = conversion.fix(pairs[2 * index], command, "particle template")
        templates.append((found.data, number(conversion, pairs[2 * index + 1], command,
                                              "weight")))
    basis = "number" if command.style().endswith("/numberbased") else "mass"
    fix = Fix(words[1], command.style(), command, conversion.step,
              data={"templates": templates, "basis": basis})
    conversion.fixes[fix.id] = fix


def insert(conversion: Conversion, command: Command):
    """insert/pack, insert/stream and insert/rate/region: their keywords, checked."""
    words = list(command.words[4:])
    data: dict = {}
    while words:
        key = words.pop(0)
        if key == "vel":
            style = words.pop(0) if words else ""
            if style != "constant":
                conversion.note(command, f"vel {style}: only constant velocities are "
                                "translated; the particles start at rest")
                del words[:6 if style in ("uniform", "gaussian") else 0]
                continue
            data["vel"] = [number(conversion, words.pop(0), command, "vel") for _ in range(3)]
        elif key in ("omega", "orientation", "set_property"):
            conversion.note(command, f"{key} (and what follows) is not translated")
            break
        elif key in INSERT_KEYWORDS:
            value = words.pop(0) if words else ""
            if key in NO_EFFECT:
                continue
            data[key] = value
        else:
            conversion.note(command, f"insertion keyword {key} (and what follows) is not "
                            "translated")
            break
    if "distributiontemplate" not in data:
        raise DeckError(f"{command.where}: {command.style()} needs distributiontemplate")
    data["distribution"] = conversion.fix(data["distributiontemplate"], command,
                                          "distribution").data
    fix = Fix(command.words[1], command.style(), command, conversion.step, data=data)
    conversion.fixes[fix.id] = fix


def read_data(conversion: Conversion, command: Command):
    """A LIGGGHTS granular data file: its box, atom types and atoms (id type diameter density
    x y z) and velocities (id vx vy vz wx wy wz)."""
    path = conversion.deck.parent / command.words[1]
    if len(command.words) > 2:
        conversion.note(command, f"read_data options {' '.join(command.words[2:])} are not "
                        "translated")
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as error:
        raise DeckError(f"{command.where}: data file {str(path)!r} cannot be read: "
                        f"{error.strerror or error}") from None
    lower, upper = [0.0] * 3, [0.0] * 3
    atoms, velocities, section = {}, {}, None
    for number_, raw in enumerate(lines[1:], start=2):   # (the first line is a title)
        line = raw.split("#")[0].strip()
        if not line:
            continue
        words = line.split()
        if words[0] in ("Atoms", "Velocities"):
            section = words[0]
            continue
        if words[0][0].isalpha():
            section = words[0]     # another section (Masses, ...): skipped
            continue
        if section is None:
            if len(words) >= 3 and words[1:3] == ["atom", "types"]:
                conversion.type_count = int(words[0])
            for axis, name in enumerate("xyz"):
                if len(words) >= 4 and words[2:4] == [f"{name}lo", f"{name}hi"]:
                    lower[axis], upper[axis] = float(words[0]), float(words[1])
        elif section == "Atoms":
            if len(words) < 7:
                raise DeckError(f"{path}:{number_}: an atom of atom_style granular has 7 values "
                                "(id type diameter density x y z)")
            atoms[int(words[0])] = [float(value) for value in words[1:7]]
        elif section == "Velocities":
            velocities[int(words[0])] = [float(value) for value in words[1:7]]
    if not atoms:
        raise DeckError(f"{command.where}: data file {str(path)!r} holds no Atoms")
    if conversion.domain is None and all(high > low for low, high in zip(lower, upper)):
        conversion.domain = {"lower": lower, "upper": upper}
        domain.box_keywords(conversion)
    rows = []
    for atom_id in sorted(atoms):
        kind, diameter, density, x, y, z = atoms[atom_id]
        vx, vy, vz, wx, wy, wz = velocities.get(atom_id, [0.0] * 6)
        rows.append({"type": int(kind), "diameter": diameter, "density": density, "x": x,
                     "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz, "wx": wx, "wy": wy,
                     "wz": wz})
    conversion.particle_tables.append({"name": Path(path).stem, "rows": rows,
                                       "line": command.line})
    overlap = _largest_overlap(rows)
    if overlap > INITIAL_OVERLAP_TOLERANCE:
        # LIGGGHTS starts from the file's positions as they are, whatever they overlap
        conversion.initial_overlap = max(conversion.initial_overlap, overlap)
        conversion.note(command, f"the atoms of the data file overlap by up to "
                        f"{100 * overlap:.3g} % of the smaller radius, more than the "
                        f"{100 * INITIAL_OVERLAP_TOLERANCE:g} % fragdem allows by default; "
                        "LIGGGHTS starts from them as they are, and so does the case "
                        "([simulation] initial_overlap_tolerance)", "approximated")


#: the largest initial overlap fragdem allows by default (fragdem.Simulation
#: initial_overlap_tolerance), as a fraction of the smaller radius
INITIAL_OVERLAP_TOLERANCE = 0.01


def _largest_overlap(rows: list[dict]) -> float:
    """The largest overlap of two atoms of a data file, as a fraction of the smaller radius."""
    from scipy.spatial import cKDTree
    if len(rows) < 2:
        return 0.0
    positions = np.array([[row["x"], row["y"], row["z"]] for row in rows])
    radii = 0.5 * np.array([row["diameter"] for row in rows])
    pairs = cKDTree(positions).query_pairs(2.0 * float(radii.max()), output_type="ndarray")
    if pairs.shape[0] == 0:
        return 0.0
    first, second = pairs[:, 0], pairs[:, 1]
    distance = np.linalg.norm(positions[first] - positions[second], axis=1)
    overlap = (radii[first] + radii[second] - distance) / np.minimum(radii[first],
                                                                     radii[second])
    return float(max(0.0, overlap.max()))
