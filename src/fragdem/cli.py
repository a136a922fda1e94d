"""The ``fragdem`` command line: run, validate and inspect case files, and plot run outputs.

    fragdem run [CASE.toml] [-o OUTDIR] [--steps N] [--threads N] [--quiet]
    fragdem run --resume OUTDIR
    fragdem validate [CASE.toml]
    fragdem info [CASE.toml]
    fragdem convert DECK -o DIR
    fragdem plot thermo|psd|events|power OUTDIR
    fragdem calibrate DATA.csv [--density RHO] [--method closed_form|simulation] [--plot PNG]
                      [--basis absolute|mass_specific] [--predict OTHER.csv] [--json FILE]

Without a case file, ``run``, ``validate`` and ``info`` use the built-in demo case
(``fragdem/data/default_case.toml``).  Invalid input is reported as ``error: <message>`` on
standard error with exit status 2; a simulation that cannot continue exits with status 1.
"""
from __future__ import annotations

import atexit
import csv
import functools
import gc
import math
import sys
import warnings
from importlib import resources
from pathlib import Path

import click
import numpy as np

from . import __version__
from .errors import SimulationError, SimulationInterrupted, ValidationError
from .parallel.whole_system import whole_system

DEFAULT_CASE = "default_case.toml"
EXIT_INVALID = 2
EXIT_SIMULATION = 1
EXIT_INTERRUPTED = 130   # SIGINT
EXIT_TERMINATED = 143    # SIGTERM


def default_case_text() -> str:
    """Text of the built-in demo case."""
    return resources.files("fragdem").joinpath("data", DEFAULT_CASE).read_text(encoding="utf-8")


def _load(case_path: Path | None):
    from .io.case import load_case, parse_case
    if case_path is None:
        return parse_case(default_case_text(), base_dir=".")
    return load_case(case_path)


def _case_label(case_path: Path | None) -> str:
    return str(case_path) if case_path is not None else f"built-in {DEFAULT_CASE}"


def _reporting(command):
    """Print ValidationError / SimulationError as one line on stderr and exit with a status."""
    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except ValidationError as error:
            click.echo(f"error: {error}", err=True)
            _end_every_rank(EXIT_INVALID)
            sys.exit(EXIT_INVALID)
        except SimulationError as error:
            click.echo(f"error: {error}", err=True)
            _end_every_rank(EXIT_SIMULATION)
            sys.exit(EXIT_SIMULATION)
    return wrapper


def _world_size_and_rank() -> tuple[int, int]:
    """(ranks, this rank) of the MPI world when started under mpirun with mpi4py imported
    (a run on several ranks imports it), else (1, 0)."""
    from .parallel.communicator import started_under_mpi
    if not started_under_mpi() or "mpi4py.MPI" not in sys.modules:
        return 1, 0
    world = sys.modules["mpi4py.MPI"].COMM_WORLD
    return world.Get_size(), world.Get_rank()


def _end_every_rank(status: int):
    """On several MPI ranks an error on one of them ends them all (MPI_Abort), so that none
    waits for it forever."""
    size, _ = _world_size_and_rank()
    if size > 1:
        sys.stderr.flush()
        sys.modules["mpi4py.MPI"].COMM_WORLD.Abort(status)


def _build(case, output_dir=None, with_outputs=True, compile_early=False, warned=None):
    """build_simulation, with Python warnings (time step) shown as ``warning:`` lines (and
    appended to ``warned`` when given)."""
    from .io.case import build_simulation
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        simulation, steps = build_simulation(case, output_dir, with_outputs=with_outputs,
                                             compile_early=compile_early)
    for warning in caught:
        click.echo(f"warning: {warning.message}", err=True)
        if warned is not None:
            warned.append(str(warning.message))
    return simulation, steps


def _resume(resume_dir: Path, case, steps, threads, output_dir=None):
    """The simulation of an earlier run's output folder, continued from its checkpoint; the
    outputs continue their series (no duplicated or missing frames and rows). Returns None
    (and says so) when the run is complete and no --steps asks for more."""
    from .io.case import CHECKPOINT_NAME, attach_outputs, load_case
    from .simulation import Simulation
    if case is not None:
        raise ValidationError(f"--resume {resume_dir}: give either a case file or --resume, "
                              "not both (the case is read from the output folder)")
    if output_dir is not None and output_dir.resolve() != resume_dir.resolve():
        raise ValidationError(f"--output {output_dir}: a resumed run continues in its own "
                              f"folder ({resume_dir}); copy that folder to continue elsewhere")
    checkpoint = resume_dir / CHECKPOINT_NAME
    if not checkpoint.exists():
        raise ValidationError(f"--resume {resume_dir}: no {CHECKPOINT_NAME} in that folder "
                              "(was output.checkpoint_every 0, or did the run stop before the "
                              "first checkpoint?)")
    loaded = load_case(resume_dir / "case.toml").with_overrides(threads=threads)
    simulation = Simulation.from_checkpoint(checkpoint, threads=loaded.model.simulation.threads)
    # (how the ranks share the run is not in checkpoints: the case's setting)
    simulation.rebalance_threshold = loaded.model.simulation.rebalance_threshold
    remaining = steps if steps is not None else max(0, loaded.steps - simulation.step)
    if steps is None and remaining == 0:
        click.echo(f"the run in {resume_dir} is complete: its checkpoint is at step "
                   f"{simulation.step} of the case's {loaded.steps}; give --steps N to run N "
                   "steps more")
        return None
    # the writers drop what was written after the checkpoint's step and the run writes it
    # again; a run that would end before the output does would lose the rest
    written = _last_output_step(resume_dir)
    if written > simulation.step + remaining:
        raise ValidationError(
            f"--steps {remaining}: the output in {resume_dir} reaches step {written}, past its "
            f"checkpoint at step {simulation.step}; resuming for {remaining} steps would end at "
            f"step {simulation.step + remaining} and drop the output after it. Give --steps "
            f"{written - simulation.step} or more, or no --steps")
    attach_outputs(simulation, loaded, resume_dir, resume=True)
    return simulation, remaining, loaded, resume_dir


def _last_output_step(folder: Path) -> int:
    """The last step of the tables with a step column in an output folder (thermo, PSD,
    breakage events; 0 without any)."""
    last = 0
    for name in ("thermo.csv", "psd.csv", "events.csv"):
        path = folder / name
        if not path.exists():
            continue
        with open(path, encoding="utf-8", newline="") as table:
            # (csv, as the writers: an event's fragment ids are one quoted field)
            for row in csv.DictReader(table):
                step = (row.get("step") or "").strip()
                if step.isdigit():
                    last = max(last, int(step))
    return last


def _checkpoint_at_the_end(simulation):
    """A run that ends between two checkpoints writes one at its last step, so that --resume
    of a finished run continues from its end (and drops nothing)."""
    from .outputs import CheckpointWriter
    for operation in simulation.operations:
        if isinstance(operation, CheckpointWriter) and simulation.step % operation.every:
            operation(simulation)


# calibrate warns that counts are overdispersed when a Pearson chi^2 as large as theirs would
# arise by chance from binomial counts with a probability below this (a chi-squared test)
OVERDISPERSED = 0.01


def _timestep_line(simulation) -> str:
    """The time-step report (for a case whose feeds insert every particle: of the sizes the
    feeds insert)."""
    report = str(simulation.timestep_report())
    if simulation.particles.count == 0:
        report += " (no particles yet: of the smallest sizes the feeds insert)"
    return report


def _wall_count(simulation) -> str:
    """"3 planes, 1 cylinder, 1 mesh": the plane, cylinder and mesh walls of a simulation
    (cylinders only where there are any)."""
    from .mesh import mesh_walls
    from .walls import CylinderWall
    meshes = mesh_walls(simulation)
    cylinders = sum(isinstance(wall, CylinderWall) for wall in simulation.walls.walls)
    planes = len(simulation.walls) - cylinders
    count = 0 if meshes is None else len(meshes.meshes)
    text = f"{planes} plane{'' if planes == 1 else 's'}, "
    if cylinders:
        text += f"{cylinders} cylinder{'' if cylinders == 1 else 's'}, "
    return text + f"{count} mesh{'' if count == 1 else 'es'}"


def conversion_lines(case) -> list[str]:
    """What a case converted from a LIGGGHTS deck says about its conversion: the deck, and the
    commands that were not translated or were translated with a difference (with their line
    numbers in the deck)."""
    section = case.model.conversion
    if section is None:
        return []
    shown = [note for note in section.notes if note.kind != "ignored"]
    missing = sum(note.kind == "untranslated" for note in section.notes)
    differ = sum(note.kind == "approximated" for note in section.notes)
    lines = [f"converted from the LIGGGHTS deck {section.source}: {missing} command"
             f"{'' if missing == 1 else 's'} not translated, {differ} translated with a "
             f"difference{':' if shown else ''}"]
    lines += [f"  line {note.line} ({note.kind}): {note.command}\n    {note.effect}"
              for note in shown]
    return lines


def _count_by_material(simulation) -> str:
    names = simulation.materials.names
    indices, counts = np.unique(simulation.particles.material, return_counts=True)
    return ", ".join(f"{names[int(i)]} {int(c)}" for i, c in zip(indices, counts))


def _skip_the_last_collection():
    """At the exit of the ``fragdem`` process, leave the objects alive then out of Python's
    last garbage collection (gc.freeze). With numba loaded, that collection walks numba's
    objects for about 0.4 s (a fifth of ``fragdem validate``); the operating system takes the
    memory back anyway. Safe here because the process is the command line's own: each command
    has closed its files (outputs, checkpoints, plots) before it returns, and objects that no
    cycle holds are still freed, with their finalizers, as the modules are torn down. Not done
    for ``import fragdem``: a library must not change how its user's process ends."""
    gc.freeze()


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fragdem")
def main():
    """fragdem: DEM of brittle spheres (LIGGGHTS Hertz + tangential history contacts,
    Bruchmueller fragmentation)."""
    atexit.unregister(_skip_the_last_collection)   # (once, however often main runs)
    atexit.register(_skip_the_last_collection)


@main.command()
@click.argument("case", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", "output_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Output folder (default: output.directory of the case).")
@click.option("--steps", type=click.IntRange(min=0), help="Run this many steps instead.")
@click.option("--threads", type=click.IntRange(min=1), help="Number of threads.")
@click.option("-q", "--quiet", is_flag=True, help="No header and no progress bar.")
@click.option("--resume", "resume_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Continue the run in this output folder from its checkpoint.h5.")
@_reporting
def run(case, output_dir, steps, threads, quiet, resume_dir):
    """Run CASE.toml (the built-in demo case without one), or --resume OUTDIR."""
    from .io.case import output_directory
    if resume_dir is not None:
        resumed = _resume(resume_dir, case, steps, threads, output_dir)
        if resumed is None:
            return
        simulation, steps, loaded, out = resumed
        case = resume_dir / "case.toml"
    else:
        loaded = _load(case).with_overrides(steps=steps, threads=threads)
        earlier = output_directory(loaded, output_dir) / "case.toml"
        if earlier.exists() and not (loaded.source is not None
                                     and earlier.resolve() == Path(loaded.source).resolve()):
            click.echo(f"warning: {earlier.parent} holds the output of an earlier run; this run "
                       "replaces it (use --resume to continue that run instead)", err=True)
        simulation, steps = _build(loaded, output_dir, compile_early=True)
        out = output_directory(loaded, output_dir)
    ranks = simulation.comm.Get_size()
    # (on several ranks: all of them, a reduction)
    start_count = simulation.thermo()["particles"] if ranks > 1 else simulation.particles.count
    if simulation.comm.Get_rank() != 0:
        quiet = True   # several MPI ranks: rank 0 reports
    if not quiet:
        click.echo(f"fragdem {__version__}: {_case_label(case)}")
        for line in conversion_lines(loaded):
            click.echo(line)
        click.echo(f"particles: {start_count}"
                   + ("" if ranks > 1 else f" ({_count_by_material(simulation)})") + "; "
                   f"walls: {_wall_count(simulation)}; materials: "
                   f"{', '.join(simulation.materials.names)}; threads: {simulation.threads}"
                   + (f" on each of {ranks} MPI ranks" if ranks > 1 else ""))
        click.echo(_timestep_line(simulation))
        click.echo(f"running {steps} steps ({steps * simulation.timestep:.4g} s), output in {out}")
    progress = False if quiet else loaded.model.output.progress
    start_wall = simulation.wall_time
    try:
        simulation.run(steps, progress=progress)
    except SimulationInterrupted as interrupted:
        click.echo(f"error: {interrupted}; continue with: fragdem run --resume {out}", err=True)
        sys.exit(EXIT_INTERRUPTED if interrupted.signal_name == "SIGINT" else EXIT_TERMINATED)
    except KeyboardInterrupt:
        click.echo(f"interrupted at step {simulation.step}; output so far in {out}", err=True)
        sys.exit(EXIT_INTERRUPTED)
    _checkpoint_at_the_end(simulation)
    wall = simulation.wall_time - start_wall
    end_count = simulation.particles.count
    row = None
    if ranks > 1:
        # every rank's share (the reductions are collective: every rank takes part)
        row = simulation.thermo()
        end_count, wall = row["particles"], row["wall_time"] - start_wall
    translational, rotational = simulation.kinetic_energy()
    balance = simulation._decomposition.balance() if ranks > 1 else None
    # (the fragmentation summary is of every rank's particles: gathered on rank 0)
    stage = simulation._fragmentation_stage
    system = whole_system(simulation) if stage is not None else simulation
    if simulation.comm.Get_rank() != 0:
        return
    mean_count = 0.5 * (start_count + end_count)
    rate = mean_count * steps / wall if wall > 0.0 else math.inf
    lost_count = row["removed_count"] if ranks > 1 else simulation.lost_count
    lost = f", {lost_count} left the domain" if lost_count else ""
    click.echo(f"done: {steps} steps (t = {simulation.time:.4g} s) in {wall:.2f} s wall time, "
               f"{rate:.3g} particle-steps/s; {end_count} particles{lost}")
    if balance is not None:
        counts = simulation._decomposition.statistics
        click.echo(f"ranks: {ranks}, {balance[0]} to {balance[1]} particles each (mean "
                   f"{end_count / ranks:.1f}, imbalance {balance[2]:.3f}: the most over the "
                   f"mean); sub-domains cut anew {counts['rebalances']} times "
                   f"({counts['imbalance_rebalances']} above rebalance_threshold "
                   f"{simulation.rebalance_threshold})")
    click.echo(f"final kinetic energy: {translational + rotational:.4g} J (translational "
               f"{translational:.4g} J, rotational {rotational:.4g} J)")
    clumps = simulation.clumps
    if stage is not None and clumps.count:
        # non-spherical particles: damage only (seed document), nothing broke
        click.echo(f"fragmentation is off: {clumps.count} clumps (non-spherical particles); "
                   f"damage tracked, largest breakage probability "
                   f"{float(clumps.breakage_probability.max()):.4g} (clumps), "
                   f"{float(simulation.particles.breakage_probability.max(initial=0.0)):.4g} "
                   "(all particles)")
    elif stage is not None:
        summary = stage.summary(system)
        if simulation.contact_model.unresolved_fragmentation:
            click.echo(f"fragmentation: {summary['fragmented_particles']} particles fragmented; "
                       f"mass-weighted mean Sauter diameter {summary['mean_sauter_diameter']:.4g} "
                       f"m; population t10 {summary['population_t10']:.4f}")
        else:
            fines = (f", fines ledger {summary['fines_mass']:.4g} kg"
                     if summary["fines_mass"] else "")
            click.echo(f"fragmentation: {summary['events']} breakage events, {summary['particles']}"
                       f" particles now; population t10 {summary['population_t10']:.4f}{fines}")
    click.echo(f"output: {out}")


@main.command()
@click.argument("case", required=False, type=click.Path(dir_okay=False, path_type=Path))
@_reporting
def validate(case):
    """Check CASE.toml completely (including the initial particles) without running it."""
    loaded = _load(case)
    warned = []
    simulation, steps = _build(loaded, with_outputs=False, warned=warned)
    caveat = (f", with {len(warned)} warning{'s' if len(warned) > 1 else ''} (above)"
              if warned else "")
    click.echo(f"{_case_label(case)}: ok{caveat} ({simulation.particles.count} particles, "
               f"{steps} steps)")


def _format_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


@main.command()
@click.argument("case", required=False, type=click.Path(dir_okay=False, path_type=Path))
@_reporting
def info(case):
    """Describe CASE.toml: time step, particles, materials, interactions, walls, contact model."""
    loaded = _load(case)
    simulation, steps = _build(loaded, with_outputs=False)
    model = loaded.model
    section = model.simulation
    echo = click.echo
    echo(f"case: {_case_label(case)}")
    for line in conversion_lines(loaded):
        echo(line)
    echo(f"simulation: timestep {section.timestep:.4g} s, {steps} steps "
         f"({steps * section.timestep:.4g} s), gravity {list(section.gravity)} m/s^2, skin "
         f"{simulation.skin if simulation.skin is not None else 'auto'}, threads "
         f"{simulation.threads}, on_leave {section.on_leave}")
    if model.domain is not None:
        echo(f"domain: lower {list(model.domain.lower)}, upper {list(model.domain.upper)}, "
             f"periodic [{', '.join(_format_value(flag) for flag in model.domain.periodic)}]")
    echo(_timestep_line(simulation))
    radii = simulation.particles.radii
    if simulation.particles.count:
        echo(f"particles: {simulation.particles.count} ({_count_by_material(simulation)}), "
             f"diameter {2 * radii.min():.4g} to {2 * radii.max():.4g} m, mass "
             f"{float(simulation.particles.masses.sum()):.4g} kg")
    else:
        echo("particles: none at the start (the feeds insert them)")
    echo("materials:")
    for material in simulation.materials.materials:
        line = (f"  {material.name}: density {material.density:.6g} kg/m^3, Young's modulus "
                f"{material.youngs_modulus:.6g} Pa, Poisson's ratio {material.poissons_ratio:g}")
        if material.breakage_e0_times_d is not None:
            line += (f", breakage E0*d {material.breakage_e0_times_d:g}, probability param "
                     f"{material.breakage_probability_param:g}, size param "
                     f"{material.breakage_size_param:g}")
        if material.energy_dissipation_coeff is not None:
            line += f", energy dissipation coeff {material.energy_dissipation_coeff:g}"
        echo(line)
    echo("interactions:")
    for interaction in model.interactions:
        name_a, name_b = interaction.materials
        others = "".join(f", {key} {value:g}" for key, value in interaction.model_dump(
            exclude={"materials", "restitution", "friction"}).items() if value is not None)
        echo(f"  {name_a} - {name_b}: restitution {interaction.restitution:g}, friction "
             f"{interaction.friction:g}{others}")
    from .io.case import wall_lines
    for line in wall_lines(simulation):   # planes, then mesh walls, with their motions
        echo(line)
    contact = model.contact_model.model_dump()
    echo("contact model: " + ", ".join(f"{key} = {_format_value(value)}"
                                       for key, value in contact.items() if value is not None))
    output = model.output
    echo(f"output: {output.directory} (vtk every {output.vtk_every or 'never'}, thermo every "
         f"{output.thermo_every or 'never'})")


@main.command()
@click.argument("deck", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", "output_dir", required=True,
              type=click.Path(file_okay=False, path_type=Path),
              help="Folder for case.toml and the files it uses.")
@_reporting
def convert(deck, output_dir):
    """Convert the LIGGGHTS input deck DECK into OUTPUT/case.toml (meshes and particle tables
    copied beside it), list what was not translated, and check that the case reads."""
    from .convert import convert_deck
    from .io.case import load_case
    result = convert_deck(deck, output_dir)
    case = result.case
    counts = ", ".join(f"{len(case.get(key, []))} {key}" for key in
                       ("materials", "walls", "meshes", "particles", "feeds"))
    click.echo(f"{result.case_path}: {counts}; {case['simulation']['steps']} steps of "
               f"{case['simulation']['timestep']:g} s")
    loaded = load_case(result.case_path)
    for line in conversion_lines(loaded):
        click.echo(line)
    ignored = sum(note.kind == "ignored" for note in result.notes)
    if ignored:
        click.echo(f"{ignored} command{'' if ignored == 1 else 's'} without effect in fragdem "
                   "(MPI, output layout, computes) are listed in [conversion] only")
    click.echo(f"next: fragdem validate {result.case_path}")


@main.group()
def plot():
    """Plot the tables a run wrote into OUTDIR (PNG next to the table)."""


def _plot(outdir: Path, table_name: str, what: str, hint: str, function,
          png_suffix: str = "") -> None:
    table = outdir if outdir.is_file() else outdir / table_name
    if not table.is_file():
        raise ValidationError(f"no {what} table {str(table)!r}: {hint}")
    png = function(table, table.with_name(f"{table.stem}{png_suffix}.png"))
    click.echo(str(png))


@plot.command("thermo")
@click.argument("outdir", type=click.Path(path_type=Path))
@_reporting
def plot_thermo_command(outdir):
    """Energies, particle count and wall power over time (OUTDIR/thermo.csv -> thermo.png)."""
    from .io.plots import plot_thermo
    _plot(outdir, "thermo.csv", "thermo", "run a case with output.thermo_every > 0 into this "
          "folder first", plot_thermo)


@plot.command("power")
@click.argument("outdir", type=click.Path(path_type=Path))
@click.option("--window", type=click.IntRange(min=1),
              help="Running mean over this many rows (default: a twentieth of the rows).")
@_reporting
def plot_power_command(outdir, window):
    """Power of each wall's drive over time and the energy delivered (the <wall>_power columns
    of OUTDIR/thermo.csv, or of a thermo CSV given directly -> thermo_power.png)."""
    from .io.plots import plot_power
    _plot(outdir, "thermo.csv", "thermo", "run a case with output.thermo_every > 0 into this "
          "folder first", functools.partial(plot_power, window=window), png_suffix="_power")


@plot.command("psd")
@click.argument("outdir", type=click.Path(path_type=Path))
@_reporting
def plot_psd_command(outdir):
    """Particle size distribution over time (OUTDIR/psd.csv -> psd.png)."""
    from .io.plots import plot_psd
    _plot(outdir, "psd.csv", "particle size distribution", "it is written by runs with "
          "fragmentation", plot_psd)


@plot.command("events")
@click.argument("outdir", type=click.Path(path_type=Path))
@_reporting
def plot_events_command(outdir):
    """Breakage events per time interval (OUTDIR/events.csv -> events.png)."""
    from .io.plots import plot_events
    _plot(outdir, "events.csv", "breakage event", "it is written by runs with fragmentation",
          plot_events)



@main.command()
@click.argument("data", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--density", type=float,
              help="Particle density [kg/m^3] for every row (velocity data, simulation method).")
@click.option("--method", type=click.Choice(["closed_form", "simulation"]), default="closed_form",
              show_default=True, help="Impact energy from 1/2 m v^2 or from fragdem wall impacts.")
@click.option("--basis", type=click.Choice(["absolute", "mass_specific"]),
              help="Energy basis of the criterion to fit (default: fit both and compare).")
@click.option("--predict", "predict_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Other data (same columns): RMS of predicted - measured probability per "
                   "particle size.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the fitted parameters (named as the material keys), their intervals, "
                   "the residual standard deviation, the misfit sizes and the prediction RMS.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path),
              help="PNG of data and fit (default: DATA_fit.png next to DATA).")
@click.option("--overdispersion", is_flag=True,
              help="Counts: widen the intervals by the Pearson dispersion (quasi-binomial), "
                   "for counts that scatter more than binomially.")
@_reporting
def calibrate(data, density, method, basis, predict_path, json_path, plot_path, overdispersion):
    """Fit the breakage threshold and probability parameter to single-impact drop tests:
    breakage_e0_times_d and breakage_probability_param (absolute basis) or
    breakage_min_specific_energy_times_d and breakage_fmat (mass-specific basis).

    DATA.csv has the columns diameter [m], energy [J] or velocity [m/s] (with density
    [kg/m^3] or --density), and probability or broken and tested. Without --basis both bases
    are fitted and the one that describes the data better is reported in full.
    """
    import json
    from .fragmentation.calibration import (compare_bases, fit_breakage, plot_calibration_fit,
                                            prediction_rms, read_breakage_data)
    table = read_breakage_data(data, density=density)
    if overdispersion and not table.has_counts:
        raise ValidationError("--overdispersion applies to counts (broken and tested columns); "
                              f"{data} holds fractions, whose least-squares intervals already "
                              "use the scatter of the data")
    other = read_breakage_data(predict_path, density=density) if predict_path else None
    sizes = np.unique(table.diameter).size
    kind = (f"counts, {int(round(float(table.tested.sum())))} particles tested"
            if table.has_counts else "measured broken fractions")
    click.echo(f"data: {data} ({table.count} points, {sizes} particle "
               f"size{'s' if sizes != 1 else ''}, {kind})")
    if basis is not None:
        result = fit_breakage(table, method=method, basis=basis, overdispersion=overdispersion)
    else:
        results, preferred = compare_bases(table, method=method, overdispersion=overdispersion)
        fits = {name: fit for name, fit in results.items() if not isinstance(fit, Exception)}
        if not fits:
            raise next(iter(results.values()))
        for name, fit in results.items():
            if name not in fits:
                click.echo(f"the {name} basis was not fitted: {fit}")
        if len(fits) == 2:
            click.echo("both energy bases fitted (AIC: lower describes the data better): "
                       + "; ".join(f"{name} AIC {fit.information_criterion:.4g}, residual "
                                   f"standard deviation {fit.residual_std:.3g}, misfit sizes "
                                   f"{[f'{d:.4g} m' for d in fit.size_dependent_misfit] or 'none'}"
                                   for name, fit in fits.items()))
            for name, fit in fits.items():
                if len(fit.size_residuals) > 1:
                    click.echo(f"  {name}: mean residual per size: " + ", ".join(
                        f"d = {row['diameter']:.4g} m {row['mean']:+.3f}"
                        for row in fit.size_residuals))
            if preferred is None:
                preferred = min(fits, key=lambda name: fits[name].information_criterion)
                click.echo(f"the data do not tell the bases apart (AIC within 2); shown: "
                           f"{preferred}, the lower")
            else:
                click.echo(f"the {preferred} basis describes the data better")
        result = fits[preferred]
    click.echo(result.summary())
    if (table.has_counts and not overdispersion and result.degrees_of_freedom > 0
            and math.isfinite(result.dispersion) and not result.size_dependent_misfit):
        # a binomial fit's intervals hold for binomial scatter (Pearson chi^2 ~ its degrees of
        # freedom); a chi^2 this large arises by chance with probability below OVERDISPERSED
        from scipy.stats import chi2
        chance = float(chi2.sf(result.dispersion * result.degrees_of_freedom,
                               result.degrees_of_freedom))
        if chance < OVERDISPERSED:
            click.echo(f"warning: the counts vary {result.dispersion:.3g} times more about the "
                       "fit than binomial counts would (Pearson dispersion; by chance with "
                       f"probability {chance:.2g}): the intervals above are too narrow for "
                       "them; rerun with --overdispersion to widen them", err=True)
    rms = None
    if other is not None:
        rms = prediction_rms(result, other)
        click.echo(f"prediction for {predict_path}: RMS of predicted - measured probability: "
                   + ", ".join(f"d = {d:.4g} m {value:.3g}" for d, value in rms.items()))
    if json_path is not None:
        from .io.atomic import atomic_write
        with atomic_write(json_path) as handle:
            handle.write(json.dumps(result.to_json(rms), indent=2, allow_nan=False) + "\n")
        click.echo(f"json: {json_path}")
    png = plot_calibration_fit(result, table,
                               plot_path if plot_path is not None
                               else data.with_name(data.stem + "_fit.png"))
    click.echo(f"plot: {png}")

if __name__ == "__main__":  # pragma: no cover
    main()
