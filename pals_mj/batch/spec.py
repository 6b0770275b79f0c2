"""The batch spec (TOML): groups of runs, each a Cartesian product of sweeps over any
:class:`~pals_mj.scenario.Scenario` field (format in docs/batch.md).

Everything is checked before any run starts; a :class:`SpecError` names the
spec's field (``group[2] 'bump': sweep.sprung_mass_kg[1] = 5000 ...``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import itertools
import json
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from pals_mj.scenario import Scenario
from pals_mj.vehicle.params import ParameterError

__all__ = ["SpecError", "RunSpec", "BatchSpec", "load_spec", "parse_spec", "default_spec_path",
           "shipped_specs",
           "SCENARIO_FIELDS", "RUN_KEYS", "scenario_from_dict"]

#: Scenario fields a spec may set (every field of Scenario, today's and future ones).
SCENARIO_FIELDS: dict[str, dataclasses.Field] = {f.name: f for f in dataclasses.fields(Scenario)}
_HINTS = {f.name: f.type for f in dataclasses.fields(Scenario)}
#: Keys of a run that are not Scenario fields: run_scenario's controller folder, and the
#: table of vehicle-parameter overrides (pals_mj.batch.vehicle).
RUN_KEYS = ("controller_dir", "vehicle")
_TOP_KEYS = ("name", "description", "defaults", "group", "sim", "record")
_GROUP_KEYS = ("name", "sweep", "sim", "random", "record")
#: Distributions of a [group.random] table: name -> (number of parameters, sampler).
_DISTRIBUTIONS = ("uniform", "integers", "choice")
_VEH = "vehicle."


def _field_default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def scenario_from_dict(d: dict) -> Scenario:
    """A Scenario from ``dataclasses.asdict`` output: fields whose type is a dataclass
    (e.g. ``sensors``) are rebuilt from their tables."""
    kw = {}
    for k, v in d.items():
        f = SCENARIO_FIELDS.get(k)
        default = _field_default(f) if f is not None else dataclasses.MISSING
        if isinstance(v, dict) and dataclasses.is_dataclass(default):
            v = type(default)(**v)
        kw[k] = v
    return Scenario(**kw)


class SpecError(ValueError):
    """The spec is malformed or names something that cannot run; the message names the field."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a batch: a scenario, its controller folder and SimConfig overrides."""

    group: str
    scenario: Scenario
    controller_dir: str | None = None
    sim: dict = field(default_factory=dict)
    vehicle: dict = field(default_factory=dict)
    """Vehicle-parameter overrides, path -> value (:mod:`pals_mj.batch.vehicle`)."""
    draw: int | None = None
    """Index of the Monte-Carlo draw ([group.random]) the run's random values come from."""
    record: bool = False
    """Write a rerun recording of the run (``record`` in the spec). Not part of the run's
    configuration or id: a recording is an extra output of the same result."""

    def config(self) -> dict:
        """The run's full configuration (JSON-able), the input of its hash."""
        return {
            "scenario": dataclasses.asdict(self.scenario),
            "controller_dir": self.controller_dir,
            "controller_files": _controller_file_hashes(self.scenario.controller,
                                                        self.controller_dir),
            "sim": dict(sorted(self.sim.items())),
            "vehicle": dict(sorted(self.vehicle.items())),
            **({"draw": self.draw} if self.draw is not None else {}),
        }

    def run_id(self, code_version: str) -> str:
        """Hash of the full configuration and the code version (16 hex digits)."""
        blob = json.dumps({"config": self.config(), "code": code_version}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class BatchSpec:
    name: str
    description: str
    runs: tuple[RunSpec, ...]
    source: dict
    """The parsed TOML, as given."""
    text: str | None = None
    """The TOML text, when read from a file."""


def default_spec_path() -> Path:
    """The shipped default spec: the paper's Section IV ride part."""
    return Path(str(resources.files("pals_mj.batch").joinpath("section_iv.toml")))


def shipped_specs() -> dict[str, Path]:
    """The specs shipped with the package, by name (``section_iv``, ``monte_carlo``)."""
    root = Path(str(resources.files("pals_mj.batch")))
    return {p.stem: p for p in sorted(root.glob("*.toml"))}


def load_spec(path: str | Path | None = None) -> BatchSpec:
    """Read and validate a spec file (default: :func:`default_spec_path`); a name of
    :func:`shipped_specs` that is not a file here means the shipped spec."""
    p = Path(path) if path is not None else default_spec_path()
    if path is not None and not p.exists() and str(path) in shipped_specs():
        p = shipped_specs()[str(path)]
    try:
        text = p.read_text()
    except OSError as e:
        raise SpecError(f"spec {p}: cannot read it ({e.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"spec {p}: not valid TOML ({e})") from None
    return parse_spec(data, text=text, base_dir=p.parent)


def _where(gi: int | None, gname: str | None) -> str:
    return "defaults" if gi is None else f"group[{gi}] {gname!r}"


def _coerce(value: Any, name: str, loc: str) -> Any:
    """The value in the Scenario field's type (TOML 2700 -> 2700.0), or SpecError."""
    if name.startswith(_VEH):
        from pals_mj.batch.vehicle import check_path

        try:
            kind = check_path(name[len(_VEH):])
        except ValueError as e:
            raise SpecError(f"{loc}: unknown vehicle parameter ({e})") from None
        return _typed(value, kind, loc)
    if name == "vehicle":
        raise SpecError(f"{loc} = {value!r}: must be a table of vehicle parameters "
                        "(dotted VehicleParams paths, damper scales)")
    if name == "controller_dir":
        if not isinstance(value, str):
            raise SpecError(f"{loc} = {value!r}: must be a folder path (a string)")
        return value
    default = _field_default(SCENARIO_FIELDS[name])
    if dataclasses.is_dataclass(default):
        # A field that is itself a parameter group (e.g. sensors): a table of its fields.
        if not isinstance(value, dict):
            raise SpecError(f"{loc} = {value!r}: must be a table of "
                            f"{type(default).__name__} fields")
        try:
            return type(default)(**value)
        except TypeError as e:
            raise SpecError(f"{loc}: {e}") from None
        except ParameterError as e:
            raise SpecError(f"{loc}: {e}") from None
    if default is None:  # an optional field: its annotation says what it takes
        hint = str(_HINTS.get(name, ""))
        kind = float if "float" in hint else int if "int" in hint else str
    else:
        kind = str if default is dataclasses.MISSING else type(default)
    return _typed(value, kind, loc)


def _typed(value: Any, kind: type, loc: str) -> Any:
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SpecError(f"{loc} = {value!r}: must be a number")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError(f"{loc} = {value!r}: must be an integer")
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise SpecError(f"{loc} = {value!r}: must be true or false")
        return value
    if kind is str and not isinstance(value, str):
        raise SpecError(f"{loc} = {value!r}: must be a string")
    return value


def _check_keys(table: Any, allowed, loc: str, what: str) -> dict:
    if not isinstance(table, dict):
        raise SpecError(f"{loc}: must be a table, got {table!r}")
    for k in table:
        if k not in allowed and not k.startswith(_VEH):
            raise SpecError(f"{loc}.{k}: unknown {what}; allowed: {', '.join(allowed)}")
    return table


def _is_distribution(v) -> bool:
    return isinstance(v, dict) and len(v) == 1 and next(iter(v)) in _DISTRIBUTIONS


def _flat(table: dict) -> dict:
    """``{"vehicle": {"front": {"damper": {"c_low_Ns_per_m": 1}}}}`` ->
    ``{"vehicle.front.damper.c_low_Ns_per_m": 1}`` (quoted dotted keys are kept)."""
    out = {}
    for k, v in table.items():
        if k == "vehicle" and isinstance(v, dict):
            stack = [(_VEH.rstrip("."), v)]
            while stack:
                pre, d = stack.pop()
                for kk, vv in d.items():
                    if isinstance(vv, dict) and not _is_distribution(vv):
                        stack.append((f"{pre}.{kk}", vv))
                    else:
                        out[f"{pre}.{kk}"] = vv
        else:
            out[k] = v
    return out


def _check_sim(sim: Any, loc: str) -> dict:
    from pals_mj.sim.config import SimConfig

    names = [f.name for f in dataclasses.fields(SimConfig)]
    _check_keys(sim, names, loc, "SimConfig field")
    try:
        Scenario().sim_config(**sim)
    except (ParameterError, ValueError, TypeError) as e:
        raise SpecError(f"{loc}: {e}") from None
    return dict(sim)


def _resolve_controller(name: str, base: Path) -> str:
    """A controller name with its file (``FILE.json``, ``path/file.py:Class``) made absolute
    against the spec's folder, so that every worker finds the same file."""
    if name.endswith(".json"):
        p = Path(name)
        return str((p if p.is_absolute() else base / p).resolve())
    mod, sep, cls = name.partition(":")
    if sep and mod.endswith(".py"):
        p = Path(mod)
        return f"{(p if p.is_absolute() else base / p).resolve()}:{cls}"
    return name


def _check_controller(name: str, controller_dir: str | None, loc: str) -> None:
    from pals_mj.controllers.runtime.registry import CONTROLLER_NAMES, controller_file_path

    if name.endswith(".json"):
        if not Path(name).is_file():
            raise SpecError(f"{loc}: controller file {name} not found")
        return
    if ":" in name:
        mod, _, cls = name.partition(":")
        if not cls:
            raise SpecError(f"{loc} = {name!r}: needs 'module:Class' or 'file.py:Class'")
        if mod.endswith(".py"):
            if not Path(mod).is_file():
                raise SpecError(f"{loc} = {name!r}: no such file {mod}")
            return
        try:
            spec = importlib.util.find_spec(mod)
        except (ImportError, ValueError):
            spec = None
        if spec is None:
            raise SpecError(f"{loc} = {name!r}: cannot find module {mod!r}")
        return
    if name not in CONTROLLER_NAMES:
        raise SpecError(f"{loc} = {name!r}: unknown scheme; one of {', '.join(CONTROLLER_NAMES)} "
                        "or 'module:Class', 'file.py:Class', 'FILE.json'")
    for kind in ("hinf", "mu"):
        if kind in name.split("-"):
            p = controller_file_path(kind, controller_dir)
            if not p.is_file():
                raise SpecError(f"{loc} = {name!r}: controller file {p} not found "
                                f"(pals synth --kind {kind}, or set controller_dir)")


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _controller_file_hashes(name: str, controller_dir: str | None) -> dict:
    """SHA-256 of the files a run's controller reads: the robust schemes' controller files,
    a FILE.json, a user's module or file."""
    from pals_mj.controllers.runtime.registry import controller_file_path

    if name.endswith(".json"):
        return {"file": _sha(Path(name))} if Path(name).is_file() else {}
    if ":" in name:
        mod = name.partition(":")[0]
        if mod.endswith(".py"):
            return {"module": _sha(Path(mod))} if Path(mod).is_file() else {}
        spec = importlib.util.find_spec(mod)
        if spec is not None and spec.origin and Path(spec.origin).is_file():
            return {"module": _sha(Path(spec.origin))}
        return {}
    out = {}
    for kind in ("hinf", "mu"):
        if kind in name.split("-"):
            p = controller_file_path(kind, controller_dir)
            if p.is_file():
                out[kind] = _sha(p)
    return out


def parse_spec(data: dict, *, text: str | None = None, base_dir: str | Path | None = None
               ) -> BatchSpec:
    """Validate a parsed spec and expand it into its runs (nothing is run)."""
    _check_keys(data, _TOP_KEYS, "spec", "key")
    name = data.get("name", "batch")
    if not isinstance(name, str) or not name:
        raise SpecError(f"name = {name!r}: must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise SpecError(f"description = {description!r}: must be a string")
    allowed = (*SCENARIO_FIELDS, *RUN_KEYS)
    defaults_in = _flat(_check_keys(data.get("defaults", {}), allowed, "defaults", "field"))
    defaults = {k: _coerce(v, k, f"defaults.{k}") for k, v in defaults_in.items()}
    top_sim = _check_sim(data.get("sim", {}), "sim")
    top_record = _check_bool(data.get("record", False), "record")
    groups = data.get("group")
    if not isinstance(groups, list) or not groups:
        raise SpecError("group: the spec needs at least one [[group]] table")
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    runs: list[RunSpec] = []
    seen: dict[str, str] = {}
    gnames: set[str] = set()
    for gi, g in enumerate(groups, 1):
        loc0 = f"group[{gi}]"
        if not isinstance(g, dict):
            raise SpecError(f"{loc0}: must be a table")
        gname = g.get("name", f"group{gi}")
        if not isinstance(gname, str) or not gname:
            raise SpecError(f"{loc0}.name = {gname!r}: must be a non-empty string")
        if gname in gnames:
            raise SpecError(f"{loc0}.name = {gname!r}: used by an earlier group")
        gnames.add(gname)
        loc = _where(gi, gname)
        _check_keys(g, (*_GROUP_KEYS, *allowed), loc, "field")
        fixed = {k: _coerce(v, k, f"{loc}: {k}") for k, v in _flat(g).items()
                 if k in allowed or k.startswith(_VEH)}
        sweep = _flat(_check_keys(g.get("sweep", {}), allowed, f"{loc}: sweep", "field"))
        axes = []
        for k, values in sweep.items():
            if k in fixed:
                raise SpecError(f"{loc}: sweep.{k}: also set as a fixed field of the group")
            if not isinstance(values, list) or not values:
                raise SpecError(f"{loc}: sweep.{k} = {values!r}: must be a non-empty list")
            axes.append([(k, _coerce(v, k, f"{loc}: sweep.{k}[{i}]"), f"sweep.{k}[{i}]")
                         for i, v in enumerate(values)])
        sim = {**top_sim, **_check_sim(g.get("sim", {}), f"{loc}: sim")}
        draws = _draws(g.get("random"), f"{loc}: random", set(fixed) | set(sweep))
        record = _check_bool(g.get("record", top_record), f"{loc}: record")
        for combo, (di, draw) in itertools.product(
                itertools.product(*axes) if axes else [()], draws):
            kw = {**defaults, **fixed}
            origin = {k: f"defaults.{k}" for k in defaults} | {k: k for k in fixed}
            for k, v, where in combo:
                kw[k] = v
                origin[k] = where
            for k, v in draw.items():
                kw[k] = v
                origin[k] = f"random.{k} (draw {di})"
            veh = {k[len(_VEH):]: kw.pop(k) for k in [k for k in kw if k.startswith(_VEH)]}
            if veh:
                from pals_mj.batch.vehicle import apply_overrides

                try:
                    apply_overrides(veh)
                except ParameterError as e:
                    keys = [origin[_VEH + k] for k in sorted(veh)]
                    raise SpecError(f"{loc}: {', '.join(keys)}: {e}") from None
            cdir = kw.pop("controller_dir", None)
            if cdir is not None:
                cpath = Path(cdir) if Path(cdir).is_absolute() else base / cdir
                if not cpath.is_dir():
                    raise SpecError(f"{loc}: {origin['controller_dir']} = {cdir!r}: "
                                    "no such folder")
                cdir = str(cpath.resolve())
            if isinstance(kw.get("controller"), str):
                kw["controller"] = _resolve_controller(kw["controller"], base)
            try:
                sc = Scenario(**kw)
            except ParameterError as e:
                msg = str(e)
                fname = msg.split(" ", 1)[0]
                where = origin.get(fname, f"{fname} (default)")
                raise SpecError(f"{loc}: {where}: {msg}") from None
            cloc = origin.get("controller", "controller")
            _check_controller(sc.controller, cdir, f"{loc}: {cloc}")
            run = RunSpec(group=gname, scenario=sc, controller_dir=cdir, sim=sim, vehicle=veh,
                          draw=di, record=record)
            key = json.dumps(run.config(), sort_keys=True)
            if key in seen:
                raise SpecError(f"{loc}: the run {_describe(sc)} is also in {seen[key]}")
            seen[key] = loc
            runs.append(run)
    return BatchSpec(name=name, description=description, runs=tuple(runs), source=data,
                     text=text)


def _check_bool(value: Any, loc: str) -> bool:
    if not isinstance(value, bool):
        raise SpecError(f"{loc} = {value!r}: must be true or false")
    return value


def _draws(table: Any, loc: str, taken: set) -> list[tuple[int | None, dict]]:
    """The group's Monte-Carlo draws: ``[(index, {field: value})]`` (one empty draw if none).

    ``[group.random]``: ``n`` draws, generator seed ``rng_seed`` (default 0), and per
    field ``{uniform = [lo, hi]}``, ``{integers = [lo, hi]}`` (hi inclusive) or
    ``{choice = [a, b, ...]}``. Draw i is the same for every sweep combination
    (a paired comparison of the schemes).
    """
    if table is None:
        return [(None, {})]
    import numpy as np

    if not isinstance(table, dict):
        raise SpecError(f"{loc}: must be a table")
    table = _flat(table)
    n = table.pop("n", None)
    rng_seed = table.pop("rng_seed", 0)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100000:
        raise SpecError(f"{loc}.n = {n!r}: must be an integer in [1, 100000]")
    if isinstance(rng_seed, bool) or not isinstance(rng_seed, int) or rng_seed < 0:
        raise SpecError(f"{loc}.rng_seed = {rng_seed!r}: must be an integer >= 0")
    if not table:
        raise SpecError(f"{loc}: names no field to draw")
    rng = np.random.default_rng(rng_seed)
    cols = {}
    for k, dist in sorted(table.items()):
        kl = f"{loc}.{k}"
        if k not in SCENARIO_FIELDS and not k.startswith(_VEH):
            raise SpecError(f"{kl}: unknown field")
        if k in taken:
            raise SpecError(f"{kl}: also set as a fixed or swept field of the group")
        if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in _DISTRIBUTIONS:
            raise SpecError(f"{kl} = {dist!r}: must be one of "
                            + ", ".join(f"{{{d} = [...]}}" for d in _DISTRIBUTIONS))
        (kind, args), = dist.items()
        if not isinstance(args, list) or not args or (kind != "choice" and len(args) != 2):
            raise SpecError(f"{kl}.{kind} = {args!r}: needs "
                            + ("a non-empty list" if kind == "choice" else "[lo, hi]"))
        if kind == "uniform":
            lo, hi = (_typed(a, float, f"{kl}.uniform") for a in args)
            vals = rng.uniform(lo, hi, n).tolist()
        elif kind == "integers":
            lo, hi = (_typed(a, int, f"{kl}.integers") for a in args)
            vals = rng.integers(lo, hi, n, endpoint=True).tolist()
        else:
            vals = [args[i] for i in rng.integers(0, len(args), n).tolist()]
        cols[k] = [_coerce(v, k, f"{kl}") for v in vals]
    return [(i, {k: v[i] for k, v in cols.items()}) for i in range(n)]


def _describe(sc: Scenario) -> str:
    return f"{sc.controller} on {sc.road} at {sc.speed_kmh:g} km/h, {sc.sprung_mass_kg:g} kg"
