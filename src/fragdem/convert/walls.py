"""Translators of the walls: ``fix mesh/surface``, ``fix wall/gran`` (primitive planes and
cylinders, meshes) and ``fix move/mesh``.

``fix mesh/surface`` applies its ``move``, ``rotate`` and ``scale`` keywords in the order they
are written, ``rotate`` about the axis through the origin by an angle in degrees (LIGGGHTS
documentation of fix mesh/surface); they become the mesh's ``transforms`` in that order.
``surface_vel`` becomes ``surface_velocity``. ``fix move/mesh`` styles ``linear``, ``rotate``
and ``wiggle`` become the motions ``constant_velocity``, ``rotation`` (omega = 2 pi / period)
and ``vibration`` (x = x0 + A sin(2 pi t / period)), starting at the step of the fix and ending
at its ``unfix``.
"""
from __future__ import annotations

import math

from .contact import not_liggghts_3, wall_model
from .deck import Command, DeckError
from .state import Conversion, Fix, number

AXES = "xyz"
IGNORED_MESH_KEYWORDS = {"curvature": 1, "curvature_tolerant": 1, "precision": 1, "heal": 1,
                         "verbose": 1, "min_feature_length": 1}


def _fix(conversion: Conversion, command: Command, **data) -> Fix:
    fix = Fix(command.words[1], command.style(), command, conversion.step, data=data)
    conversion.fixes[fix.id] = fix
    return fix


def mesh_surface(conversion: Conversion, command: Command):
    words = list(command.words[4:])
    data = {"file": None, "type": None, "transforms": [], "surface_velocity": None,
            "used": False}
    while words:
        key = words.pop(0)
        if key == "file":
            data["file"] = words.pop(0)
        elif key == "type":
            data["type"] = int(number(conversion, words.pop(0), command, "type"))
        elif key == "scale":
            data["transforms"].append({"scale": number(conversion, words.pop(0), command,
                                                       "scale")})
        elif key == "move":
            data["transforms"].append({"move": [number(conversion, words.pop(0), command, "move")
                                                for _ in range(3)]})
        elif key == "rotate":
            if len(words) < 6 or words[0] != "axis" or words[4] != "angle":
                raise DeckError(f"{command.where}: rotate needs 'axis ax ay az angle a': "
                                f"{command.text!r}")
            axis = [number(conversion, word, command, "rotate axis") for word in words[1:4]]
            angle = number(conversion, words[5], command, "rotate angle")
            del words[:6]
            data["transforms"].append({"rotate": {"axis": axis, "angle_degrees": angle}})
        elif key == "surface_vel":
            data["surface_velocity"] = [number(conversion, words.pop(0), command, "surface_vel")
                                        for _ in range(3)]
        elif key in IGNORED_MESH_KEYWORDS:
            del words[:IGNORED_MESH_KEYWORDS[key]]
        else:
            conversion.note(command, f"mesh/surface keyword {key} (and what follows) is not "
                            "translated")
            break
    if data["file"] is None:
        conversion.note(command, "a mesh not read from a file (generate, fix) is not "
                        "translated")
        return
    if data["type"] is None:
        raise DeckError(f"{command.where}: mesh/surface needs 'type T' (the material)")
    if command.style() != "mesh/surface" and command.style() not in (
            "mesh/surface/planar", "mesh/surface/stress"):
        conversion.note(command, f"mesh modules of {command.style()} are not translated; the "
                        "mesh is a plain wall", "approximated")
    _fix(conversion, command, **data)


def wall_gran(conversion: Conversion, command: Command):
    first = command.words[4] if len(command.words) > 4 else ""
    if first not in ("model", "primitive", "mesh") and _is_number(first):
        # fix wall/gran kn kt gamman gammat xmu dampflag zplane lo hi (LAMMPS)
        raise not_liggghts_3(command, "fix wall/gran with positional coefficients",
                             "Fix wall/gran: Invalid model specified")
    words = wall_model(conversion, command, list(command.words[4:]))
    if "primitive" in words:
        _primitive(conversion, command, words[words.index("primitive") + 1:])
    elif "mesh" in words:
        _mesh_walls(conversion, command, words[words.index("mesh") + 1:])
    else:
        conversion.note(command, "a wall/gran that is neither primitive nor mesh is not "
                        "translated")


def _primitive(conversion: Conversion, command: Command, words: list[str]):
    if len(words) < 4 or words[0] != "type":
        raise DeckError(f"{command.where}: primitive needs 'type T STYLE ...': {command.text!r}")
    material_type = int(number(conversion, words[1], command, "type"))
    style, rest = words[2], words[3:]
    data = {"type": material_type}
    if style in ("xplane", "yplane", "zplane"):
        data.update(kind="plane", axis=AXES.index(style[0]),
                    offset=number(conversion, rest[0], command, style))
        rest = rest[1:]
    elif style in ("xcylinder", "ycylinder", "zcylinder"):
        if len(rest) < 3:
            raise DeckError(f"{command.where}: {style} needs R c1 c2: {command.text!r}")
        data.update(kind="cylinder", axis=style[0],
                    radius=number(conversion, rest[0], command, f"{style} radius"),
                    centre=[number(conversion, word, command, style) for word in rest[1:3]])
        rest = rest[3:]
    else:
        conversion.note(command, f"primitive wall {style} is not translated (fragdem has plane "
                        "and cylinder primitives)")
        return
    while rest:
        key = rest.pop(0)
        if key == "shear" and len(rest) >= 2:
            data["shear"] = (rest[0], number(conversion, rest[1], command, "shear"))
            del rest[:2]
        else:
            conversion.note(command, f"wall/gran keyword {key} (and what follows) is not "
                            "translated")
            break
    _fix(conversion, command, **data)


def _mesh_walls(conversion: Conversion, command: Command, words: list[str]):
    if len(words) < 4 or words[0] != "n_meshes" or words[2] != "meshes":
        raise DeckError(f"{command.where}: mesh needs 'n_meshes N meshes ID ...': "
                        f"{command.text!r}")
    count = int(number(conversion, words[1], command, "n_meshes"))
    ids = words[3:3 + count]
    for mesh_id in ids:
        mesh = conversion.fix(mesh_id, command, "mesh")
        if mesh.style.split("/")[0:2] != ["mesh", "surface"]:
            raise DeckError(f"{command.where}: {mesh_id!r} is a {mesh.style}, not a "
                            "mesh/surface")
        mesh.data["used"] = True
        mesh.data["wall_step"] = conversion.step
    rest = words[3 + count:]
    if rest:
        conversion.note(command, f"wall/gran mesh options {' '.join(rest)} are not translated")
    _fix(conversion, command, kind="meshes", meshes=ids)


def move_mesh(conversion: Conversion, command: Command):
    words = list(command.words[4:])
    if len(words) < 3 or words[0] != "mesh":
        raise DeckError(f"{command.where}: move/mesh needs 'mesh ID STYLE ...': "
                        f"{command.text!r}")
    mesh = conversion.fix(words[1], command, "mesh")
    style, args = words[2], words[3:]

    def numbers(values, what):
        return [number(conversion, word, command, what) for word in values]

    def after(key, count):
        if key not in args:
            raise DeckError(f"{command.where}: move/mesh {style} needs '{key}': "
                            f"{command.text!r}")
        start = args.index(key) + 1
        return args[start:start + count]

    if style == "linear":
        spec = {"type": "constant_velocity", "velocity": numbers(args[:3], "linear")}
    elif style == "rotate":
        period = numbers(after("period", 1), "period")[0]
        if period == 0.0:
            raise DeckError(f"{command.where}: move/mesh rotate period must be non-zero")
        # LIGGGHTS rotate: omega = 2 pi / period about axis (right-hand rule)
        spec = {"type": "rotation", "point": numbers(after("origin", 3), "origin"),
                "axis": numbers(after("axis", 3), "axis"),
                "angular_velocity": 2.0 * math.pi / period}
    elif style == "wiggle":
        period = numbers(after("period", 1), "period")[0]
        # LIGGGHTS wiggle: x = x0 + A sin(2 pi t / period)
        spec = {"type": "vibration", "amplitude": numbers(after("amplitude", 3), "amplitude"),
                "frequency": 1.0 / period, "phase": 0.0}
    else:
        conversion.note(command, f"move/mesh {style} is not translated (fragdem has linear, "
                        "rotate and wiggle); the mesh does not move")
        return
    _fix(conversion, command, mesh=mesh.id, spec=spec)


def surface_velocity_of(fix: Fix):
    return fix.data.get("surface_velocity")


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True
