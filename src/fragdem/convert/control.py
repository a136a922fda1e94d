"""Translators of the run and output commands: ``run``, ``unfix``, ``thermo``, ``dump``,
``restart``, and the commands that change nothing in fragdem.

``run N`` advances the step by N, ``run N upto`` to N. A case runs once, so the case's number
of steps is the last step of the deck; what the deck changes between its runs is kept where
the case can say it (a feed's or a motion's start and end time) and listed where it cannot.
"""
from __future__ import annotations

from .deck import Command, DeckError
from .state import Conversion, Fix, number

#: commands that set up LIGGGHTS itself (MPI, memory, messages, computes for its output):
#: they change nothing in what fragdem computes
NO_EFFECT = {
    "newton": "Newton's third law across processors: fragdem always uses it",
    "communicate": "MPI ghost communication", "comm_modify": "MPI ghost communication",
    "processors": "MPI domain decomposition", "echo": "echo of the input",
    "log": "the log file", "print": "a message", "neigh_modify": "fragdem checks the neighbour"
    " list every step", "compute": "a compute for LIGGGHTS output",
    "thermo_style": "the columns of LIGGGHTS' thermo output (thermo.csv has fixed columns)",
    "thermo_modify": "LIGGGHTS' thermo output", "soft_particles": "a memory setting", "hard_particles": "a check of "
    "particle stiffness", "undump": "a dump", "dump_modify": "a dump", "label": "a label",
    "clear": "", "uncompute": "a compute", "variable": "",
}
#: fixes that fragdem does anyway or that change nothing it computes
NO_EFFECT_FIXES = {
    "check/timestep/gran": "a time-step check (fragdem checks the Rayleigh time itself)",
    "ave/time": "LIGGGHTS output", "print": "LIGGGHTS output", "ave/atom": "LIGGGHTS output",
}


def run(conversion: Conversion, command: Command):
    words = command.words
    if len(words) < 2:
        raise DeckError(f"{command.where}: run needs a number of steps")
    steps = int(number(conversion, words[1], command, "run N"))
    rest = list(words[2:])
    upto = "upto" in rest
    if upto:
        rest.remove("upto")
    while rest:
        key = rest.pop(0)
        if key in ("pre", "post") and rest:
            rest.pop(0)
        elif key in ("start", "stop") and rest:
            rest.pop(0)
        else:
            conversion.note(command, f"run option {key} (and what follows) is not translated")
            break
    target = steps if upto else conversion.step + steps
    if target < conversion.step:
        raise DeckError(f"{command.where}: run {steps} upto is before the current step "
                        f"{conversion.step}")
    conversion.step = target
    conversion.runs += 1
    conversion.variables.thermo.update(step=conversion.step, time=conversion.time,
                                       elapsed=float(conversion.step))


def unfix(conversion: Conversion, command: Command):
    fix_id = command.words[1]
    fix = conversion.fixes.pop(fix_id, None)
    if fix is None:
        raise DeckError(f"{command.where}: unfix {fix_id}: no such fix")
    fix.end_step = conversion.step
    conversion.removed_fixes.append(fix)
    if fix.style in ("wall/gran", "mesh/surface", "gravity", "property/global",
                     "mesh/surface/planar", "mesh/surface/stress") and conversion.step > 0:
        conversion.note(command, f"removes {fix.style} {fix_id} at step {conversion.step}: "
                        "walls, gravity and properties hold for the whole case in fragdem; "
                        "it stays", "approximated")


def thermo(conversion: Conversion, command: Command):
    conversion.thermo_every = int(number(conversion, command.words[1], command, "thermo N"))


def dump(conversion: Conversion, command: Command):
    words = command.words
    if len(words) < 5:
        raise DeckError(f"{command.where}: dump needs ID group style N file")
    style, every = words[3], int(number(conversion, words[4], command, "dump N"))
    if style.startswith("mesh/"):
        conversion.note(command, f"dump {style}: fragdem writes the walls into vtk/ with the "
                        "particles", "ignored")
        return
    if style not in ("custom/vtk", "atom/vtk"):
        conversion.note(command, f"dump {style}: fragdem writes VTK files (vtk/particles_*.vtu"
                        ") every N steps instead", "approximated")
    if conversion.vtk_every is None or every < conversion.vtk_every:
        conversion.vtk_every = every


def restart(conversion: Conversion, command: Command):
    every = int(number(conversion, command.words[1], command, "restart N"))
    if every > 0:
        conversion.checkpoint_every = every
        conversion.note(command, "restart files: fragdem writes checkpoint.h5 every N steps "
                        "(fragdem run --resume)", "approximated")


def integrate(conversion: Conversion, command: Command):
    """``fix ID GROUP nve/sphere``: velocity Verlet, as fragdem always does; its group says
    which atoms of the particle tables move (:func:`fragdem.convert.lattice.integrated_rows`)."""
    group = command.words[2]
    if group != "all" and group not in conversion.groups:
        conversion.groups.setdefault(group, set())   # (made before any atom: empty)
    conversion.integration_groups.append(group)
    conversion.fixes[command.words[1]] = Fix(command.words[1], command.style(), command,
                                             conversion.step)
    conversion.note(command, "velocity Verlet integration, as fragdem always does: no effect "
                    "in fragdem", "ignored")


def ignored(conversion: Conversion, command: Command):
    conversion.note(command, f"{NO_EFFECT.get(command.name) or command.name}: no effect in "
                    "fragdem", "ignored")


def ignored_fix(conversion: Conversion, command: Command):
    conversion.note(command, f"{NO_EFFECT_FIXES[command.style()]}: no effect in fragdem",
                    "ignored")
