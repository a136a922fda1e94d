"""Translators of the contact model and the material properties: ``pair_style gran``,
``pair_coeff`` and ``fix property/global``.

The names are those the sub-model declarations of :mod:`fragdem.contact.submodels.registry`
give: every parameter declares its LIGGGHTS name (``coefficientRestitution``,
``cohesionEnergyDensity``, ...) and its scope (per material: ``peratomtype``; per pair:
``peratomtypepair``; for the model: ``scalar``), and every sub-model its LIGGGHTS model name.
"""
from __future__ import annotations

from ..contact.submodels import registry
from .deck import Command, DeckError
from .state import Conversion, number

#: LIGGGHTS value style of each parameter scope
STYLE_OF_SCOPE = {"material": "peratomtype", "pair": "peratomtypepair", "global": "scalar"}
#: pair_style keywords naming a sub-model, and the slot each fills
MODEL_KEYWORDS = {"model": "normal", "tangential": "tangential",
                  "rolling_friction": "rolling_friction", "cohesion": "cohesion"}
#: pair_style settings of LIGGGHTS and the contact model keys they set
SETTINGS = {"limitForce": "limit_force", "tangential_damping": "tangential_damping"}
#: the granular pair styles of LAMMPS and LIGGGHTS 1.x (positional coefficients kn kt gamman
#: gammat xmu dampflag): LIGGGHTS 3.8 refuses them ("ERROR: Invalid pair style", measured)
OLD_STYLES = ("gran/hertz/history", "gran/hooke/history", "gran/hooke")


def not_liggghts_3(command: Command, what: str, liggghts_error: str) -> DeckError:
    """The error of a command that LIGGGHTS 3.x does not have: the deck is of an older
    syntax, and LIGGGHTS 3.8 refuses it too."""
    return DeckError(f"{command.where}: {what} is the syntax of LAMMPS and LIGGGHTS 1.x, not "
                     f"LIGGGHTS 3.x: LIGGGHTS 3.8 refuses it as well ({liggghts_error!r}). "
                     "fragdem convert reads LIGGGHTS 3.x decks; rewrite the command in its 3.x "
                     "form (pair_style gran model ... tangential ..., fix wall/gran model ... "
                     "primitive type ..., fix insert/pack or insert/rate/region for fix pour)")


def by_liggghts_name() -> dict:
    """{LIGGGHTS property name: the Parameter declaring it}, of every sub-model."""
    return {parameter.liggghts_name: parameter
            for parameter in registry.parameters().values()}


def property_global(conversion: Conversion, command: Command):
    words = command.words
    if len(words) < 6:
        raise DeckError(f"{command.where}: property/global needs a name, a style and values: "
                        f"{command.text!r}")
    name, style, values = words[4], words[5], words[6:]
    parameter = by_liggghts_name().get(name)
    if parameter is None:
        conversion.note(command, f"sets the property {name}, which no fragdem contact "
                        "sub-model reads")
        return
    expected = STYLE_OF_SCOPE[parameter.scope]
    if style != expected:
        raise DeckError(f"{command.where}: {name} is set per "
                        f"{'material pair' if parameter.scope == 'pair' else parameter.scope} "
                        f"in fragdem: LIGGGHTS style {expected!r} expected, not {style!r}")
    what = f"{name}"
    if parameter.scope == "global":
        value = number(conversion, values[0], command, what)
    elif parameter.scope == "material":
        value = [number(conversion, word, command, what) for word in values]
    else:
        count = int(number(conversion, values[0], command, f"{name} size"))
        flat = [number(conversion, word, command, what) for word in values[1:]]
        if len(flat) != count * count:
            raise DeckError(f"{command.where}: {name} peratomtypepair {count} needs "
                            f"{count * count} values, found {len(flat)}")
        value = [flat[row * count:(row + 1) * count] for row in range(count)]
    conversion.properties[parameter.name] = (parameter.scope, value, command.line)


def pair_style(conversion: Conversion, command: Command):
    words = list(command.words[1:])
    style = words.pop(0) if words else ""
    chosen = dict(registry.SLOTS)
    settings = {}
    if style in OLD_STYLES:
        raise not_liggghts_3(command, f"pair_style {style}", "Invalid pair style")
    if style != "gran":
        raise DeckError(f"{command.where}: pair_style {style}: only pair_style gran is "
                        "converted")
    else:
        while words:
            key = words.pop(0)
            value = words.pop(0) if words else ""
            if key in MODEL_KEYWORDS:
                slot = MODEL_KEYWORDS[key]
                try:
                    chosen[slot] = registry.model(slot, value).name
                except KeyError:
                    known = [model.liggghts_name for model in registry.MODELS[slot]]
                    if slot in ("normal", "tangential"):
                        raise DeckError(f"{command.where}: pair_style gran {key} {value}: "
                                        f"fragdem has the {slot} models {known}; a deck "
                                        "with another one is not converted") from None
                    conversion.note(command, f"{key} {value}: fragdem has {known}; the case "
                                    f"has {slot} = 'off'")
            elif key in SETTINGS:
                if value not in ("on", "off"):
                    raise DeckError(f"{command.where}: {key} {value} must be on or off")
                settings[SETTINGS[key]] = value == "on"
            elif key == "surface" and value == "default":
                continue
            elif key == "surface" and value == "multicontact":
                conversion.note(command, "surface multicontact (LIGGGHTS' correction of the "
                                "contacts of a sphere pressed by several neighbours at once, "
                                "with fix multicontact/halfspace) is not a fragdem model: the "
                                "case computes each contact on its own, as surface default")
            else:
                conversion.note(command, f"pair_style gran option {key} {value}: no "
                                "counterpart in fragdem's contact model")
    conversion.pair_model = {**chosen, **settings}
    conversion.pair_line = command.line


def pair_coeff(conversion: Conversion, command: Command):
    if command.words[1:] != ("*", "*"):
        conversion.note(command, "pair_coeff for some types only: the contact model of "
                        "pair_style applies to every pair in fragdem", "approximated")


def wall_model(conversion: Conversion, command: Command, words: list[str]) -> list[str]:
    """The model keywords of a ``fix wall/gran``, compared with the pair model (fragdem has
    one contact model for particles and walls); returns the other words."""
    rest, index = [], 0
    given = {}
    while index < len(words):
        key = words[index]
        if key in MODEL_KEYWORDS and index + 1 < len(words):
            given[MODEL_KEYWORDS[key]] = words[index + 1]
            index += 2
        elif key in SETTINGS and index + 1 < len(words):
            given[SETTINGS[key]] = words[index + 1] == "on"
            index += 2
        else:
            rest.append(key)
            index += 1
    pair = {**registry.SLOTS, "limit_force": False, "tangential_damping": True,
            **(conversion.pair_model or {})}   # (the ContactModel defaults)
    differ = []
    for slot, value in given.items():
        if slot in registry.SLOTS:
            try:
                value = registry.model(slot, value).name
            except KeyError:
                pass
        if pair.get(slot) != value:
            differ.append(f"{slot} {value}")
    if differ:
        conversion.note(command, f"the wall's model ({', '.join(differ)}) differs from the pair "
                        "model: fragdem uses the pair model for walls too", "approximated")
    return rest
