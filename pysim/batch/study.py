"""Study files: parse and check a batch description (TOML) before anything runs.

Why check everything first: a batch of a thousand runs that dies at run 400
because run 400's override key was misspelt costs the user the whole wait.
So every problem that can be found from the files is collected here and
reported together, each naming the fix (house style), and the base system is
loaded once with a representative case's overrides so that unknown override
keys and a broken base system are caught by the engine's own checks.

Format: see docs/batch.md.  A :class:`Study` is plain data (paths, numbers,
strings) so it pickles cheaply to worker processes and Dask workers; nothing
in it holds an FMU.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

TOP_KEYS = {"system", "runs", "seed", "metrics", "traces", "simulation", "overrides", "sampling", "vary",
            "cases", "run", "report"}
METHODS = ("grid", "list", "random", "lhs", "sobol")
DISTRIBUTIONS = ("uniform", "normal")
VARY_KEYS = {"values", "distribution", "low", "high", "mean", "std", "also"}
SAMPLING_KEYS = {"method", "region", "scramble"}
REGION_KEYS = {"callable", "args", "settings", "model_from", "max_tries"}
RUN_KEYS = {"timeout_s", "timeout_factor", "min_timeout_s"}
REPORT_KEYS = {"metric", "band", "x", "y"}
SIM_KEYS = {"step", "stop_time"}
TRACES = ("none", "all", "failed")
DEFAULT_MAX_TRIES = 10_000
DEFAULT_TIMEOUT_FACTOR = 20.0
MAX_RUNS = 1_000_000  # every case is drawn up front and journaled: ~1 KiB of memory each (see docs/batch.md)
DEFAULT_MIN_TIMEOUT_S = 5.0  # 20 x a 35-ms median is 0.7 s, yet such a run can take over 2 s at load 6 on 2 cores


class StudyError(ValueError):
    """The study file is invalid; the message lists every problem found and how to fix it."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = source
        self.problems = list(problems)
        super().__init__(f"invalid study {source}:\n  - " + "\n  - ".join(self.problems))


@dataclass(frozen=True)
class Vary:
    """One varied quantity: an override key and how it is sampled."""

    key: str
    values: tuple[Any, ...] | None = None  # grid
    distribution: str | None = None  # random / lhs / sobol
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    also: tuple[str, ...] = ()  # further override keys that get the same value (e.g. initial.I)


@dataclass(frozen=True)
class Region:
    """Rejection sampling: keep a proposal only if ``callable`` says it lies inside."""

    target: str  # "module:callable"
    args: dict[str, str]  # the callable's argument name -> varied key
    settings: dict[str, float]
    model_from: str | None
    max_tries: int


@dataclass(frozen=True)
class Study:
    """A checked study; every path absolute."""

    source: str
    text: str  # the study file as written (goes into study.json)
    system: Path
    runs: int
    seed: int
    method: str
    vary: tuple[Vary, ...]
    cases: tuple[dict[str, Any], ...]  # method "list"
    metrics: tuple[str, ...]
    traces: str | tuple[int, ...]
    overrides: dict[str, Any]
    step: float | None
    stop_time: float | None
    region: Region | None = None
    scramble: bool = True
    timeout_s: float | None = None
    timeout_factor: float = DEFAULT_TIMEOUT_FACTOR
    min_timeout_s: float = DEFAULT_MIN_TIMEOUT_S
    report: dict[str, Any] = field(default_factory=dict)

    @property
    def keys(self) -> tuple[str, ...]:
        """The sampled columns, in study order."""
        if self.method == "list":
            seen: list[str] = []
            for case in self.cases:
                seen += [k for k in case if k not in seen]
            return tuple(seen)
        return tuple(v.key for v in self.vary)

    def fingerprint(self) -> str:
        """Identifies the batch a journal belongs to: what the study and its base system file say
        (their parsed TOML, so an edited comment, blank line or spelling of a number such as 1e-3
        for 0.001 is no change; a reordered table is, as it can reorder columns or a design's
        dimensions) and the run count."""
        h = hashlib.sha256()
        h.update(_meaning(self.text.encode()))
        h.update(_meaning(self.system.read_bytes()) if self.system.exists() else b"")
        h.update(json.dumps({"runs": self.runs}).encode())
        return h.hexdigest()[:16]

    def legacy_fingerprint(self) -> str:
        """The fingerprint of the study's text, as journals written before :meth:`fingerprint` read
        the meaning have it: such a journal is still resumed."""
        h = hashlib.sha256()
        h.update(self.text.encode())
        h.update(self.system.read_bytes() if self.system.exists() else b"")
        h.update(json.dumps({"runs": self.runs}).encode())
        return h.hexdigest()[:16]

    def keeps_trace(self, run: int, status: str | None = None) -> bool:
        """Whether run ``run``'s trace is kept ("failed": decided once the status is known)."""
        if self.traces == "all":
            return True
        if self.traces == "failed":
            return status is None or status != "completed"
        if self.traces == "none":
            return False
        return run in self.traces


def _meaning(text: bytes) -> bytes:
    """A TOML file's parsed content as canonical JSON (keys in file order); its bytes when it is not TOML."""
    try:
        return json.dumps(tomllib.loads(text.decode()), default=str, allow_nan=True).encode()
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        return text


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _key_ok(key: Any) -> bool:
    if not isinstance(key, str):
        return False
    comp, dot, name = key.partition(".")
    return bool(comp and dot and name)


def import_callable(target: str) -> Any:
    """``"module:callable"`` -> the object (raises ValueError naming the problem)."""
    module, sep, attr = target.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"'{target}' must look like \"module:callable\"")
    try:
        mod = importlib.import_module(module)
    except Exception as exc:
        raise ValueError(f"cannot import module '{module}': {type(exc).__name__}: {exc}") from None
    try:
        return getattr(mod, attr)
    except AttributeError:
        names = sorted(n for n in dir(mod) if not n.startswith("_"))
        raise ValueError(f"module '{module}' has no '{attr}'; it has: {', '.join(names)}") from None


class _Parser:
    """Collects every problem of a study table (house style: report all, not the first)."""

    def __init__(self, data: dict[str, Any], source: str, base_dir: Path) -> None:
        self.data = data
        self.source = source
        self.base_dir = base_dir
        self.problems: list[str] = []

    def bad(self, text: str) -> None:
        self.problems.append(text)

    def unknown(self, where: str, table: dict[str, Any], allowed: set[str]) -> None:
        extra = sorted(set(table) - allowed)
        if extra:
            self.bad(f"unknown keys in {where}: {extra}; allowed: {', '.join(sorted(allowed))}")

    def table(self, name: str) -> dict[str, Any]:
        t = self.data.get(name, {})
        if not isinstance(t, dict):
            self.bad(f"[{name}] must be a table")
            return {}
        return t

    def parse(self, text: str, runs_override: int | None) -> Study:
        d = self.data
        self.unknown("the study", d, TOP_KEYS)
        system = self.system(d.get("system"))
        sampling = self.table("sampling")
        self.unknown("[sampling]", sampling, SAMPLING_KEYS)
        method = sampling.get("method", self.default_method(d))
        if method not in METHODS:
            self.bad(f"[sampling] method = {method!r} is not one of {', '.join(METHODS)}")
        vary = self.vary(d.get("vary", {}), method)
        cases = self.cases(d.get("cases"), method)
        region = self.region(sampling.get("region"), method, vary)
        runs = self.runs(d.get("runs"), runs_override, method, vary, cases)
        seed = d.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            self.bad(f"seed must be a non-negative integer, got {seed!r}")
            seed = 0
        metrics = d.get("metrics", [])
        if not isinstance(metrics, list) or not all(isinstance(m, str) and m for m in metrics):
            self.bad(f"metrics must be a list of summary keys, e.g. [\"rotation_onset_s\"]; got {metrics!r}")
            metrics = []
        overrides = self.table("overrides")
        for key in overrides:
            if not _key_ok(key):
                self.bad(f"[overrides] key {key!r} must look like component.name (e.g. \"plant.b_u\")")
        sim = self.table("simulation")
        self.unknown("[simulation]", sim, SIM_KEYS)
        for k, v in sim.items():
            if k in SIM_KEYS and (not _is_number(v) or v <= 0):
                self.bad(f"[simulation] {k} must be a number > 0 (seconds), got {v!r}")
        run = self.table("run")
        self.unknown("[run]", run, RUN_KEYS)
        for k, v in run.items():
            if k in RUN_KEYS and (not _is_number(v) or v <= 0):
                self.bad(f"[run] {k} must be a number > 0, got {v!r}")
        report = self.table("report")
        self.unknown("[report]", report, REPORT_KEYS)
        if "metric" in report and report["metric"] not in metrics:
            self.bad(f"[report] metric {report['metric']!r} is not among the collected metrics {metrics}")
        band = report.get("band")
        if band is not None and not (isinstance(band, list) and len(band) == 2 and all(map(_is_number, band))
                                     and band[0] < band[1]):
            self.bad(f"[report] band must be [low, high] with low < high, got {band!r}")
        traces = self.traces(d.get("traces", "none"))
        if self.problems:
            raise StudyError(self.source, self.problems)
        return Study(
            source=self.source, text=text, system=system, runs=runs, seed=seed, method=method, vary=vary,
            cases=cases, metrics=tuple(metrics), traces=traces, overrides=dict(overrides),
            step=sim.get("step"), stop_time=sim.get("stop_time"), region=region,
            scramble=bool(sampling.get("scramble", True)),
            timeout_s=run.get("timeout_s"), timeout_factor=float(run.get("timeout_factor", DEFAULT_TIMEOUT_FACTOR)),
            min_timeout_s=float(run.get("min_timeout_s", DEFAULT_MIN_TIMEOUT_S)), report=dict(report),
        )

    @staticmethod
    def default_method(d: dict[str, Any]) -> str:
        """[[cases]] means a list, values everywhere a grid, otherwise random sampling."""
        if "cases" in d:
            return "list"
        vary = d.get("vary")
        if isinstance(vary, dict) and vary and all(isinstance(v, dict) and "values" in v for v in vary.values()):
            return "grid"
        return "random"

    def system(self, ref: Any) -> Path:
        if not isinstance(ref, str) or not ref:
            self.bad('system = "path/to/system.toml" is missing (the base system every run starts from)')
            return Path()
        p = Path(ref)
        p = (p if p.is_absolute() else self.base_dir / p).resolve()
        if not p.is_file():
            self.bad(f"system file {ref!r} not found (looked at {p}; relative paths are relative to the study file)")
        return p

    def vary(self, raw: Any, method: str) -> tuple[Vary, ...]:
        if method == "list":
            if raw:
                self.bad("[vary] is not used with method = \"list\"; put the values in [[cases]]")
            return ()
        if not isinstance(raw, dict) or not raw:
            self.bad('[vary."component.name"] tables are missing: say what varies, e.g. [vary."initial.q_u"]')
            return ()
        out = []
        for key, spec in raw.items():
            where = f'[vary."{key}"]'
            if not _key_ok(key):
                self.bad(f"{where}: the key must look like component.name (e.g. \"plant.b_u\", \"initial.q_u\")")
            if not isinstance(spec, dict):
                self.bad(f"{where} must be a table")
                continue
            self.unknown(where, spec, VARY_KEYS)
            also = spec.get("also", [])
            if not isinstance(also, list) or not all(_key_ok(a) for a in also):
                self.bad(f"{where}: also must be a list of override keys, got {also!r}")
                also = []
            if method == "grid":
                values = spec.get("values")
                if not isinstance(values, list) or not values:
                    self.bad(f"{where}: a grid needs values = [...] (a non-empty list)")
                    continue
                out.append(Vary(key, values=tuple(values), also=tuple(also)))
                continue
            dist = spec.get("distribution", "uniform")
            if dist not in DISTRIBUTIONS:
                self.bad(f"{where}: distribution {dist!r} is not one of {', '.join(DISTRIBUTIONS)}")
                continue
            low, high = spec.get("low"), spec.get("high")
            for name, v in (("low", low), ("high", high)):
                if v is not None and not _is_number(v):
                    self.bad(f"{where}: {name} must be a finite number, got {v!r}")
            if dist == "uniform" and (low is None or high is None):
                self.bad(f"{where}: a uniform distribution needs low and high")
                continue
            if _is_number(low) and _is_number(high) and low >= high:
                self.bad(f"{where}: bounds reversed or empty: low = {low} >= high = {high}; swap them")
                continue
            mean, std = spec.get("mean"), spec.get("std")
            if dist == "normal":
                if not _is_number(mean) or not _is_number(std) or std <= 0:
                    self.bad(f"{where}: a normal distribution needs mean and std > 0, got mean={mean!r} std={std!r}")
                    continue
                if (low is not None and mean < low) or (high is not None and mean > high):
                    self.bad(f"{where}: mean {mean} lies outside the bounds [{low}, {high}]")
            out.append(Vary(key, distribution=dist, low=low, high=high, mean=mean, std=std, also=tuple(also)))
        return tuple(out)

    def cases(self, raw: Any, method: str) -> tuple[dict[str, Any], ...]:
        if method != "list":
            if raw is not None:
                self.bad("[[cases]] is only used with [sampling] method = \"list\"")
            return ()
        if not isinstance(raw, list) or not raw or not all(isinstance(c, dict) and c for c in raw):
            self.bad("method = \"list\" needs [[cases]] tables, each with override keys and values")
            return ()
        for i, case in enumerate(raw):
            for key in case:
                if not _key_ok(key):
                    self.bad(f"[[cases]] #{i}: key {key!r} must look like component.name")
        return tuple(dict(c) for c in raw)

    def region(self, raw: Any, method: str, vary: tuple[Vary, ...]) -> Region | None:
        if raw is None:
            return None
        if not isinstance(raw, dict):
            self.bad("[sampling.region] must be a table")
            return None
        self.unknown("[sampling.region]", raw, REGION_KEYS)
        if method != "random":
            self.bad(f"[sampling.region] (rejection sampling) needs method = \"random\", not {method!r}")
        target = raw.get("callable")
        if not isinstance(target, str):
            self.bad('[sampling.region] callable = "module:callable" is missing')
            return None
        try:
            import_callable(target)
        except ValueError as exc:
            self.bad(f"[sampling.region] callable: {exc}")
        args = raw.get("args", {})
        keys = [v.key for v in vary]
        if not isinstance(args, dict) or not args:
            self.bad('[sampling.region] args = { q_u = "initial.q_u", ... } is missing (argument -> varied key)')
            args = {}
        for arg, key in args.items():
            if key not in keys:
                self.bad(f"[sampling.region] args.{arg} = {key!r} is not a varied key; varied: {', '.join(keys)}")
        for v in vary:
            if v.key in args.values() and (v.low is None or v.high is None):
                self.bad(f'[vary."{v.key}"]: a key the region tests needs low and high (the proposal box)')
        settings = raw.get("settings", {})
        if not isinstance(settings, dict) or not all(_is_number(x) for x in settings.values()):
            self.bad(f"[sampling.region] settings must be a table of numbers, got {settings!r}")
            settings = {}
        max_tries = raw.get("max_tries", DEFAULT_MAX_TRIES)
        if not isinstance(max_tries, int) or isinstance(max_tries, bool) or max_tries < 1:
            self.bad(f"[sampling.region] max_tries must be an integer >= 1, got {max_tries!r}")
            max_tries = DEFAULT_MAX_TRIES
        model_from = raw.get("model_from")
        if model_from is not None and not isinstance(model_from, str):
            self.bad(f"[sampling.region] model_from must be a component name, got {model_from!r}")
        return Region(target, dict(args), dict(settings), model_from, max_tries)

    def runs(self, raw: Any, override: int | None, method: str, vary: tuple[Vary, ...],
             cases: tuple[dict[str, Any], ...]) -> int:
        if method == "grid":
            n = math.prod(len(v.values or ()) for v in vary) if vary else 0
            if raw is not None and raw != n:
                self.bad(f"runs = {raw!r} but the grid has {n} points; leave runs out for a grid")
        elif method == "list":
            n = len(cases)
            if raw is not None and raw != n:
                self.bad(f"runs = {raw!r} but there are {n} [[cases]]; leave runs out for a list")
        else:
            if raw is None:
                self.bad(f"runs = N is missing (how many samples of the {method} scheme)")
                return 1
            n = raw
        if override is not None:
            if n and isinstance(n, int) and override > n and method in ("grid", "list"):
                self.bad(f"--runs {override} is more than the {n} cases of this {method}")
            n = override
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            self.bad(f"the number of runs must be an integer >= 1, got {n!r} (zero runs would do nothing)")
            return 1
        if n > MAX_RUNS:
            self.bad(f"{n:,} runs is more than the {MAX_RUNS:,} one study can hold (every case is drawn and kept in "
                     "memory before the first run); split it into several studies (each with its own seed), or use --runs")
            return 1
        return n

    def traces(self, raw: Any) -> str | tuple[int, ...]:
        if isinstance(raw, bool):
            return "all" if raw else "none"
        if isinstance(raw, str) and raw in TRACES:
            return raw
        if isinstance(raw, list) and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in raw):
            return tuple(raw)
        self.bad(f"traces must be one of {', '.join(TRACES)}, true/false or a list of run indices; got {raw!r}")
        return "none"


def parse_study(path: str | Path, runs: int | None = None) -> Study:
    """Read and check a study file's own content (the base system is checked by :func:`check_study`)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise StudyError(str(path), ["file not found"]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(str(path), [f"not valid TOML: {exc}"]) from None
    return _Parser(data, str(path), path.resolve().parent).parse(text, runs)
