"""From what the translators collected (:class:`fragdem.convert.state.Conversion`) to the
mapping of a case file.

Atom type T becomes the material ``typeT``; each pair of types in use gets an
``[[interactions]]`` entry with the pair properties the chosen sub-models read. Primitive planes
get the normal that points into the box (LIGGGHTS planes touch from both sides, fragdem planes
from one). A particle distribution whose templates have several atom types becomes one
particle group or feed per type, with the type's share of the count, volume or rate.
"""
from __future__ import annotations

import math

import numpy as np

from ..contact.submodels import registry
from . import lattice
from .deck import DeckError
from .state import Conversion, Fix, Note

#: density given to an atom type that only walls use (a wall's density enters nothing)
WALL_ONLY_DENSITY = 1000.0


def material_name(material_type: int) -> str:
    return f"type{material_type}"


class Assembler:
    def __init__(self, conversion: Conversion):
        self.conversion = conversion
        self.used_types: list[int] = []
        self.pack_feeds: list[dict] = []     # insert/pack that refills: feeds

    def note(self, fix: Fix, effect: str, kind: str = "untranslated"):
        self.conversion.note(fix.command, effect, kind)

    def use(self, material_type: int, where) -> str:
        count = self.conversion.type_count
        if count is not None and not 1 <= material_type <= count:
            raise DeckError(f"{where.command.where}: atom type {material_type} is not in "
                            f"1..{count} (create_box)")
        if material_type not in self.used_types:
            self.used_types.append(material_type)
        return material_name(material_type)

    @property
    def dt(self) -> float:
        return self.conversion.timestep

    # -- the whole case ---------------------------------------------------------------------
    def build(self) -> dict:
        conversion = self.conversion
        missing = []
        if conversion.timestep is None:
            missing.append("timestep command")
        if conversion.step == 0:
            missing.append("run command with steps")
        if missing:
            raise DeckError(f"{conversion.deck.name}: the deck cannot be converted: it has no "
                            + " and no ".join(missing))
        walls = self.walls()
        particles = self.particle_groups()
        feeds = self.feeds()
        meshes = self.meshes()     # (after the feeds, which mark their insertion faces)
        if not particles and not feeds:
            raise DeckError(f"{conversion.deck.name}: the deck cannot be converted: no "
                            "particles come from it (no read_data, insert/pack, insert/stream "
                            "or insert/rate/region that fragdem can translate; see the notes)")
        case = {"simulation": self.simulation(), "contact_model": self.contact_model()}
        if conversion.domain is not None:
            case["domain"] = {"lower": conversion.domain["lower"],
                              "upper": conversion.domain["upper"],
                              "periodic": [word == "p" for word in conversion.boundary]}
        case["materials"] = self.materials()
        case["interactions"] = self.interactions(case["contact_model"])
        for key, value in (("walls", walls), ("meshes", meshes), ("particles", particles),
                           ("feeds", feeds)):
            if value:
                case[key] = value
        output = {}
        if conversion.thermo_every is not None:
            output["thermo_every"] = conversion.thermo_every
        output["vtk_every"] = conversion.vtk_every or 0
        if conversion.checkpoint_every is not None:
            output["checkpoint_every"] = conversion.checkpoint_every
        case["output"] = output
        return case

    def simulation(self) -> dict:
        conversion = self.conversion
        section = {"timestep": conversion.timestep, "steps": conversion.step}
        if conversion.gravity is not None:
            section["gravity"] = conversion.gravity
        if conversion.skin is not None:
            section["skin"] = conversion.skin
        if conversion.sort_every is not None:
            section["sort_every"] = conversion.sort_every
        if conversion.initial_overlap > 0.0:
            # (the next percent above the data file's largest overlap)
            section["initial_overlap_tolerance"] = min(
                0.99, math.ceil(100.0 * conversion.initial_overlap + 1e-9) / 100.0)
        return section

    def contact_model(self) -> dict:
        chosen = dict(self.conversion.pair_model or registry.SLOTS)
        if self.conversion.pair_model is None:
            raise DeckError(f"{self.conversion.deck.name}: the deck has no pair_style gran: "
                            "the contact model is not known")
        read = read_parameters(chosen)
        for name, (scope, value, line) in self.conversion.properties.items():
            if scope == "global" and name in read:
                chosen[name] = value
        return chosen

    def _property(self, name: str, what: str):
        found = self.conversion.properties.get(name)
        if found is None:
            parameter = registry.parameters()[name]
            raise DeckError(f"{self.conversion.deck.name}: fix property/global "
                            f"{parameter.liggghts_name} is required ({what})")
        return found[1]

    def materials(self) -> list[dict]:
        conversion = self.conversion
        youngs = self._property("youngs_modulus", "the Young's modulus of each atom type")
        poisson = self._property("poissons_ratio", "the Poisson's ratio of each atom type")
        entries = []
        for material_type in sorted(self.used_types):
            if material_type > len(youngs) or material_type > len(poisson):
                raise DeckError(f"{conversion.deck.name}: youngsModulus and poissonsRatio have "
                                f"{len(youngs)} values: atom type {material_type} has none")
            densities = sorted(conversion.type_densities.get(material_type, ()))
            density = densities[0] if densities else WALL_ONLY_DENSITY
            if len(densities) > 1:
                conversion.notes.append(_density_note(material_type, densities))
            entries.append({"name": material_name(material_type), "density": density,
                            "youngs_modulus": youngs[material_type - 1],
                            "poissons_ratio": poisson[material_type - 1]})
        return entries

    def interactions(self, contact_model: dict) -> list[dict]:
        read = read_parameters(contact_model)
        pair_names = [name for name in registry.parameters("pair") if name in read]
        for name, (scope, value, line) in self.conversion.properties.items():
            if scope in ("pair", "global") and name not in read:
                parameter = registry.parameters()[name]
                self.conversion.notes.append(_unread_note(line, parameter.liggghts_name))
        entries = []
        types = sorted(self.used_types)
        for position, type_a in enumerate(types):
            for type_b in types[position:]:
                entry = {"materials": [material_name(type_a), material_name(type_b)]}
                for name in pair_names:
                    matrix = self._property(name, f"a pair parameter that {read[name]} reads")
                    if max(type_a, type_b) > len(matrix):
                        raise DeckError(f"{self.conversion.deck.name}: "
                                        f"{registry.parameters()[name].liggghts_name} has "
                                        f"{len(matrix)} types: atom type "
                                        f"{max(type_a, type_b)} has none")
                    entry[name] = matrix[type_a - 1][type_b - 1]
                entries.append(entry)
        return entries

    # -- walls ------------------------------------------------------------------------------
    def walls(self) -> list[dict]:
        entries = []
        for fix in self.conversion.active("wall/gran"):
            kind = fix.data.get("kind")
            if kind == "meshes":
                continue
            if fix.start_step > 0:
                self.note(fix, f"the wall appears at step {fix.start_step}: in the case it is "
                          "there from the start", "approximated")
            material = self.use(fix.data["type"], fix)
            shear = fix.data.get("shear")
            if kind == "plane":
                entries.append(self._plane(fix, material, shear))
            else:
                entries.append(self._cylinder(fix, material, shear))
        return entries

    def _plane(self, fix: Fix, material: str, shear) -> dict:
        axis, offset = fix.data["axis"], fix.data["offset"]
        normal = [0.0, 0.0, 0.0]
        domain = self.conversion.domain
        if domain is None:
            normal[axis] = 1.0
            self.note(fix, "a primitive plane without a box: its normal is taken along +"
                      f"{'xyz'[axis]}", "approximated")
        else:
            middle = 0.5 * (domain["lower"][axis] + domain["upper"][axis])
            # towards the inside of the box (LIGGGHTS planes touch from both sides)
            normal[axis] = 1.0 if offset <= middle else -1.0
        point = [0.0, 0.0, 0.0]
        point[axis] = offset
        entry = {"type": "plane", "material": material, "point": point, "normal": normal,
                 "name": fix.id}
        if shear is not None:
            direction, speed = shear
            if direction not in "xyz" or len(direction) != 1:
                self.note(fix, f"shear {direction}: not a direction x, y or z")
            else:
                velocity = [0.0, 0.0, 0.0]
                velocity[("xyz").index(direction)] = speed
                entry["velocity"] = velocity
        return entry

    def _cylinder(self, fix: Fix, material: str, shear) -> dict:
        """A primitive x/y/zcylinder: LIGGGHTS' c1 c2 are the other two axes in cyclic order
        (xcylinder: y z, ycylinder: z x, zcylinder: x y; measured with LIGGGHTS 3.8)."""
        axis = fix.data["axis"]
        c1, c2 = fix.data["centre"]
        point = {"x": [0.0, c1, c2], "y": [c2, 0.0, c1], "z": [c1, c2, 0.0]}[axis]
        entry = {"type": "cylinder", "material": material, "axis": axis,
                 "radius": fix.data["radius"], "point": point, "name": fix.id}
        if shear is None:
            return entry
        direction, speed = shear
        if direction not in ("x", "y", "z"):
            self.note(fix, f"shear {direction}: not a direction x, y or z; the cylinder does "
                      "not move")
        elif direction == axis:
            entry["axial_velocity"] = speed
        elif axis == "y":
            # (LIGGGHTS 3.8 gives the contacts of a ycylinder sheared across its axis a
            # velocity along the normal, measured: nothing in fragdem does that)
            self.note(fix, f"shear {direction} {speed:g} across the axis of a ycylinder: "
                      "LIGGGHTS gives its contacts a velocity along the normal, which fragdem "
                      "does not have; the cylinder does not move")
        else:
            # LIGGGHTS 3.8 turns an x- or zcylinder sheared across its axis at vshear rad/s
            # about +axis (measured), with the wall velocity taken at the particle's centre
            entry["angular_velocity"] = speed
            self.note(fix, f"shear {direction} {speed:g}: the cylinder turns at {speed:g} "
                      f"rad/s about +{axis} (angular_velocity, as LIGGGHTS 3.8 does); LIGGGHTS "
                      "takes the wall velocity at the particle's centre (omega r), fragdem at "
                      "the contact point (omega R)", "approximated")
        return entry

    def meshes(self) -> list[dict]:
        conversion = self.conversion
        motions: dict[str, list[Fix]] = {}
        for fix in conversion.active("move/mesh"):
            motions.setdefault(fix.data["mesh"], []).append(fix)
        entries = []
        for fix in conversion.active("mesh/surface", "mesh/surface/planar", "mesh/surface/stress"):
            if not fix.data.get("used"):
                if not fix.data.get("face"):
                    self.note(fix, "a mesh that no wall/gran uses: not in the case", "ignored")
                continue
            entry = {"file": self.copy(fix.data["file"], fix), "material":
                     self.use(fix.data["type"], fix), "name": fix.id}
            if fix.data.get("wall_step", 0) > 0:
                # LIGGGHTS' wall/gran given after a run up to step S acts from the set-up
                # force evaluation of the next run, at the positions of step S
                entry["contacts_from"] = fix.data["wall_step"] * self.dt
            transforms = fix.data["transforms"]
            if len(transforms) == 1 and "scale" in transforms[0]:
                entry["scale"] = transforms[0]["scale"]
            elif transforms:
                entry["transforms"] = transforms
            if fix.data.get("surface_velocity") is not None:
                entry["surface_velocity"] = fix.data["surface_velocity"]
            for position, motion in enumerate(motions.get(fix.id, [])):
                if position == 0:
                    entry["motion"] = self.motion(motion)
                else:
                    self.note(motion, f"a further motion of mesh {fix.id} (from step "
                              f"{motion.start_step}): a fragdem mesh has one motion; the "
                              "case keeps the first")
            entries.append(entry)
        return entries

    def motion(self, fix: Fix) -> dict:
        spec = dict(fix.data["spec"])
        if fix.start_step > 0:
            spec["start_time"] = fix.start_step * self.dt
        if fix.end_step is not None:
            spec["end_time"] = fix.end_step * self.dt
        return spec

    def copy(self, relative: str, fix: Fix) -> str:
        """The name of a file of the deck in the case folder (meshes/NAME), to be copied."""
        source = (self.conversion.deck.parent / relative).resolve()
        if not source.is_file():
            raise DeckError(f"{fix.command.where}: file {relative!r} does not exist "
                            f"({source})")
        for existing, path in self.conversion.files.items():
            if path == source:
                return existing
        name = f"meshes/{source.name}"
        counter = 1
        while name in self.conversion.files:
            counter += 1
            name = f"meshes/{source.stem}_{counter}{source.suffix}"
        self.conversion.files[name] = source
        return name

    # -- particles --------------------------------------------------------------------------
    def particle_groups(self) -> list[dict]:
        groups = []
        self.split_held_tables()
        for table in self.conversion.particle_tables:
            for row in table["rows"]:
                self.use_type_quietly(row["type"])
                # (create_atoms' densities are known only after the deck's set commands)
                self.conversion.type_densities.setdefault(row["type"], set()).add(
                    row["density"])
            group = {"file": f"{table['name']}.csv"}
            if table.get("held"):
                group["held"] = True
            groups.append(group)
        for fix in self.conversion.active("insert/pack"):
            groups.extend(self.pack(fix))
        return groups

    def split_held_tables(self):
        """The atoms of the tables that no fix nve/sphere integrates go to tables of their own
        whose particles are held: they never move, as in LIGGGHTS; unlike LIGGGHTS, no other
        particle touches them (said in a note where other particles exist)."""
        conversion = self.conversion
        moving = lattice.integrated_rows(conversion)
        if not conversion.integration_groups:
            conversion.notes.append(Note(
                0, "(no fix nve/sphere)", "the deck has no fix nve/sphere: LIGGGHTS moves no "
                "particle; the case moves them all, as fragdem always integrates",
                "approximated"))
        if moving is None:
            return
        tables = []
        held_count = 0
        for index, table in enumerate(conversion.particle_tables):
            rows = table["rows"]
            kept = [row for number, row in enumerate(rows) if (index, number) in moving]
            held = [row for number, row in enumerate(rows) if (index, number) not in moving]
            if kept:
                tables.append({**table, "rows": kept})
            if held:
                tables.append({**table, "name": f"{table['name']}_held", "rows": held,
                               "held": True})
                held_count += len(held)
        conversion.particle_tables = tables
        if held_count:
            others = (len(tables) > sum(1 for table in tables if table.get("held"))
                      or conversion.active("insert/pack", "insert/stream", "insert/rate/region"))
            command = conversion.active("nve/sphere")[0].command
            effect = (f"{held_count} atoms are in no group that a fix nve/sphere integrates: "
                      "LIGGGHTS never moves them, and the case holds them where they are "
                      "([[particles]] held = true)")
            if others:
                effect += ("; unlike LIGGGHTS' atoms, held particles are not touched by the "
                           "others, which pass through them")
            conversion.note(command, effect, "approximated" if others else "ignored")

    def use_type_quietly(self, material_type: int):
        if material_type not in self.used_types:
            self.used_types.append(material_type)

    def shares(self, fix: Fix) -> list[dict]:
        """One entry per atom type of the fix's distribution: its material, its size
        distribution, and its shares of the number, volume and mass."""
        distribution = fix.data["distribution"]
        templates = distribution["templates"]
        weights = np.array([weight for _, weight in templates], dtype=float)
        if not weights.sum() > 0.0:
            raise DeckError(f"{fix.command.where}: the distribution's weights sum to zero")
        weights = weights / weights.sum()
        diameters = np.array([2.0 * data["radius"] for data, _ in templates])
        densities = np.array([data["density"] for data, _ in templates])
        volumes = math.pi / 6.0 * diameters ** 3
        masses = densities * volumes
        if distribution["basis"] == "mass":
            number = weights / masses
        else:
            number = weights.copy()
        number = number / number.sum()
        volume = number * volumes / float(np.sum(number * volumes))
        mass = number * masses / float(np.sum(number * masses))
        result = []
        for material_type in dict.fromkeys(data["type"] for data, _ in templates):
            mine = np.array([data["type"] == material_type for data, _ in templates])
            if mine.sum() == 1:
                size = {"kind": "monodisperse", "diameter": float(diameters[mine][0])}
            else:
                size = {"kind": "discrete", "diameters": diameters[mine].tolist(),
                        "fractions": (weights[mine] / weights[mine].sum()).tolist(),
                        "basis": distribution["basis"]}
            result.append({"material": self.use(material_type, fix), "distribution": size,
                           "number": float(number[mine].sum()),
                           "volume": float(volume[mine].sum()), "mass": float(mass[mine].sum()),
                           "mean_mass": float(np.sum(number[mine] * masses[mine])
                                              / number[mine].sum())})
        return result

    def region(self, fix: Fix, region_id: str) -> dict | None:
        found = self.conversion.regions.get(region_id)
        if found is None:
            raise DeckError(f"{fix.command.where}: region {region_id!r} is not defined")
        kind = found.get("unsupported") or ("mesh/tet" if found["type"] == "tet_mesh" else None)
        if kind is not None:
            self.note(fix, f"region {region_id} is a {kind} region: fragdem inserts into "
                      "block and cylinder regions only; nothing is inserted")
            return None
        return dict(found)

    def velocity(self, fix: Fix) -> list[float]:
        return fix.data.get("vel", [0.0, 0.0, 0.0])

    def seed(self, fix: Fix) -> int:
        return int(float(fix.data.get("seed", 0))) % (2 ** 63)

    def pack(self, fix: Fix) -> list[dict]:
        data = fix.data
        region = self.region(fix, data.get("region", ""))
        if region is None:
            return []
        every = data.get("insert_every", "once")
        if every != "once" and fix.end_step is not None and "particles_in_region" in data:
            return self.refill(fix, region, int(float(every)))
        if every != "once":
            self.note(fix, f"insert_every {every}: LIGGGHTS refills the region every {every} "
                      "steps; the case fills it once at the start", "approximated")
        if fix.start_step > 0:
            self.note(fix, f"LIGGGHTS inserts these particles at step {fix.start_step}; the "
                      "case inserts them at the start", "approximated")
        if data.get("all_in", "no") != "yes":
            self.note(fix, "all_in no: LIGGGHTS keeps only the centres inside the region; "
                      "fragdem keeps whole spheres inside", "approximated")
        shares = self.shares(fix)
        counts = None
        if "particles_in_region" in data:
            total = int(float(data["particles_in_region"]))
            counts = _split(total, [share["number"] for share in shares])
        elif "mass_in_region" in data:
            mass = float(data["mass_in_region"])
            counts = [int(round(mass * share["mass"] / share["mean_mass"])) for share in shares]
            self.note(fix, f"mass_in_region {mass:g} kg: the case inserts the number of "
                      "particles of the mean mass that holds it", "approximated")
        elif "volumefraction_region" not in data:
            self.note(fix, "insert/pack without particles_in_region, mass_in_region or "
                      "volumefraction_region: nothing is inserted")
            return []
        groups = []
        for position, share in enumerate(shares):
            insert = {"region": region, "distribution": share["distribution"],
                      "seed": self.seed(fix) + position}
            if counts is not None:
                insert["count"] = counts[position]
            else:
                insert["volume_fraction"] = float(data["volumefraction_region"]) \
                    * share["volume"]
            insert.update(self.attempts(fix))
            # LIGGGHTS inserts what fits and warns: so does the case, naming the counts
            insert["on_shortfall"] = "warn"
            groups.append({"material": share["material"], "velocity": self.velocity(fix),
                           "insert": insert})
        return groups

    def attempts(self, fix: Fix) -> dict:
        """LIGGGHTS' tries: maxattempt (default 50) per particle, pooled over a packet (fix
        insert/pack and insert/rate/region documentation: "a total of M tries ..., where
        M = # of inserted particles * ma")."""
        return {"max_attempts": int(float(fix.data.get("maxattempt", 50))),
                "pooled_attempts": True}

    def refill(self, fix: Fix, region: dict, every: int) -> list[dict]:
        """insert/pack insert_every N until its unfix: LIGGGHTS tops the region up to
        particles_in_region every N steps, the first time at once. The case: a feed into the
        region that tops it up to that many particles (centres inside) every N steps, until
        the unfix."""
        data = fix.data
        start, end = fix.start_step * self.dt, fix.end_step * self.dt
        total = int(float(data["particles_in_region"]))
        shares = self.shares(fix)
        counts = _split(total, [share["number"] for share in shares])
        if len(shares) > 1:
            self.note(fix, f"particles_in_region {total} of {len(shares)} atom types: each "
                      "type's feed tops the region up to its share of the count, "
                      f"{', '.join(str(count) for count in counts)}, counting its own type "
                      "(LIGGGHTS counts them all together)", "approximated")
        self.note(fix, f"insert_every {every} tops the region up to {total} particles every "
                  f"{every} steps until step {fix.end_step}: a feed with top_up_count; its "
                  f"packets come one step earlier (step {fix.start_step}, LIGGGHTS' "
                  f"{fix.start_step + 1}, and so on)", "approximated")
        for position, share in enumerate(shares):
            entry = {"material": share["material"], "region": region,
                     "distribution": share["distribution"], "velocity": self.velocity(fix),
                     "top_up_count": counts[position], "every": every,
                     "seed": self.seed(fix) + position, "end_time": end, **self.attempts(fix)}
            if start > 0.0:
                entry["start_time"] = start
            self.pack_feeds.append(entry)
        return []

    # -- feeds ------------------------------------------------------------------------------
    def feeds(self) -> list[dict]:
        feeds = list(self.pack_feeds)
        for fix in self.conversion.active("insert/rate/region", "insert/stream"):
            feeds.extend(self.feed(fix))
        return feeds

    def window(self, fix: Fix) -> dict:
        start = fix.start_step
        if "start" in fix.data:
            start = max(start, int(float(fix.data["start"])))
        window = {}
        if start > 0:
            window["start_time"] = start * self.dt
        if fix.end_step is not None:
            if fix.end_step <= start:
                return {"never": True}
            window["end_time"] = fix.end_step * self.dt
        return window

    def feed(self, fix: Fix) -> list[dict]:
        data = fix.data
        rates = [key for key in ("massrate", "particlerate") if key in data]
        if len(rates) != 1:
            self.note(fix, f"{fix.style} needs one of massrate or particlerate: nothing is "
                      "inserted")
            return []
        window = self.window(fix)
        if window.pop("never", False):
            self.note(fix, "removed before it inserts anything", "ignored")
            return []
        if "duration" in data:
            self.note(fix, f"duration {data['duration']}: pulsed insertion is not translated; "
                      "the case inserts continuously")
        if data.get("overlapcheck") == "no":
            self.note(fix, "overlapcheck no: the case places the particles off the others and "
                      "the walls (as overlapcheck yes)", "approximated")
        if "random_distribute" in data:
            self.note(fix, f"random_distribute {data['random_distribute']} is not translated "
                      "(fragdem draws the sizes of each packet its own way)")
        stream = fix.style == "insert/stream"
        if stream:
            base = self.stream_geometry(fix)
            if base is None:
                return []
        else:
            region = self.region(fix, data.get("region", ""))
            if region is None:
                return []
            base = {"region": region, "every": int(float(data.get("insert_every", 100)))}
            if "insert_every" not in data:
                self.note(fix, "insert/rate/region without insert_every: every 100 steps",
                          "approximated")
        rate = float(data[rates[0]])
        caps = {key: data[key] for key in ("nparticles", "mass")
                if key in data and data[key] != "INF"}
        feeds = []
        for position, share in enumerate(self.shares(fix)):
            entry = {"material": share["material"], **base,
                     "distribution": share["distribution"], "velocity": self.velocity(fix),
                     "seed": self.seed(fix) + position, **window}
            if rates[0] == "massrate":
                entry["mass_rate"] = rate * share["mass"]
            else:
                entry["particle_rate"] = rate * share["number"]
            if stream:
                if "maxattempt" in data:
                    entry["max_attempts"] = int(float(data["maxattempt"]))
            else:
                entry.update(self.attempts(fix))
            if stream and data.get("all_in") == "yes":
                entry["all_in"] = True
            self.cap(entry, caps, share)
            feeds.append(entry)
        return feeds

    def cap(self, entry: dict, caps: dict, share: dict):
        """nparticles / mass: the feed's max_count / max_mass (this share of them)."""
        if "nparticles" in caps:
            entry["max_count"] = max(1, int(round(float(caps["nparticles"]) * share["number"])))
        if "mass" in caps:
            entry["max_mass"] = float(caps["mass"]) * share["mass"]

    def stream_geometry(self, fix: Fix) -> dict | None:
        """The keys of an insert/stream feed of its own: mode, face, extrude_length or every."""
        data = fix.data
        face_id = data.get("insertion_face")
        if face_id is None:
            self.note(fix, "insert/stream without insertion_face: nothing is inserted")
            return None
        face = self.conversion.fixes.get(face_id) or next(
            (removed for removed in self.conversion.removed_fixes if removed.id == face_id),
            None)
        if face is None or "file" not in face.data:
            raise DeckError(f"{fix.command.where}: insertion_face {face_id!r} is not a mesh "
                            "read from a file")
        if "vel" not in data:
            raise DeckError(f"{fix.command.where}: insert/stream needs 'vel constant vx vy vz' "
                            "(the velocity the particles cross the face with); the deck gives "
                            "none")
        face.data["face"] = True
        entry = {"mode": "stream"}
        transforms = face.data["transforms"]
        if not transforms or (len(transforms) == 1 and "scale" in transforms[0]):
            entry["face"] = {"file": self.copy(face.data["file"], face)}
            if transforms:
                entry["face"]["scale"] = transforms[0]["scale"]
        else:
            vertices, triangles = self.face_geometry(face)
            entry["face"] = {"vertices": vertices.tolist(), "triangles": triangles.tolist()}
        # (exactly one of the two, as LIGGGHTS 3.8 demands)
        given = [key for key in ("extrude_length", "insert_every") if key in data]
        if len(given) != 1:
            raise DeckError(f"{fix.command.where}: insert/stream needs exactly one of "
                            "extrude_length and insert_every (the depth of a packet); the deck "
                            f"gives {' and '.join(given) or 'neither'}")
        if given == ["extrude_length"]:
            entry["extrude_length"] = float(data["extrude_length"])
        else:
            entry["every"] = int(float(data["insert_every"]))
        self.note(fix, "insert/stream: the particles move at the given velocity until they "
                  "cross the face, as in LIGGGHTS, but while held LIGGGHTS' particles push "
                  "those they overlap and fragdem's are unseen by every contact; fragdem's "
                  "packets come one step earlier (step 0, LIGGGHTS' step 1)", "approximated")
        return entry

    def face_geometry(self, face: Fix):
        import trimesh
        from ..mesh import apply_transforms
        path = (self.conversion.deck.parent / face.data["file"]).resolve()
        loaded = trimesh.load(str(path), force="mesh", process=True)
        vertices = apply_transforms(np.asarray(loaded.vertices, dtype=float),
                                    face.data["transforms"])
        return vertices, np.asarray(loaded.faces, dtype=np.int64)


def read_parameters(chosen: dict) -> dict[str, str]:
    """{parameter: "slot = 'model'"} of the parameters the chosen sub-models read (their
    declarations)."""
    read = {}
    for slot in registry.SLOTS:
        sub_model = registry.model(slot, chosen[slot])
        for parameter in sub_model.parameters:
            read.setdefault(parameter.name, f"{slot} = {sub_model.name!r}")
    return read


def _split(total: int, shares: list[float]) -> list[int]:
    """``total`` split by ``shares`` into integers that add up to it (largest remainders)."""
    raw = [total * share for share in shares]
    counts = [int(math.floor(value)) for value in raw]
    order = sorted(range(len(raw)), key=lambda k: raw[k] - counts[k], reverse=True)
    for k in order[:total - sum(counts)]:
        counts[k] += 1
    return counts


def _density_note(material_type, densities):
    from .state import Note
    return Note(0, f"particle templates of atom type {material_type}",
                f"densities {densities}: a fragdem material has one density; the case uses "
                f"{densities[0]:g} kg/m^3 for all of them", "approximated")


def _unread_note(line, liggghts_name):
    from .state import Note
    return Note(line, f"fix property/global {liggghts_name}",
                f"{liggghts_name} is read by no chosen sub-model (in LIGGGHTS neither): not "
                "in the case", "ignored")


def assemble(conversion: Conversion) -> dict:
    """The case mapping of a read deck."""
    return Assembler(conversion).build()


__all__ = ["assemble", "material_name", "WALL_ONLY_DENSITY"]
