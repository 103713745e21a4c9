"""Facts the docs quote that drift when the code changes: the model count and the HIL scenarios' limits.

Why a test: both were found false once (the docs said "all four models" when the package had
seven, and quoted a 20 ms silence limit the scenarios no longer had). A doc states them in
prose, so nothing else notices when a model is added or a scenario's timing is changed. Each
check reads the number from the code (the exporter's list of models, the scenario files, the
bridge's defaults) and the phrase from the docs, and fails naming the file and the phrase.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from fmus.build import PACKAGE_DIR
from fmus.frontend import model_classes, parse_package
from hil.bridge.settings import Timing
from hil.emulator.launcher import WATCHDOG_TICKS as FIRMWARE_WATCHDOG_TICKS
from hil.virtual_bench.config import BenchConfig

ROOT = Path(__file__).resolve().parent.parent
# docs/fmu-export.md still says "All four FMUs" on main; it is being edited on another branch, so it
# joins this list when that edit is merged.
DOCS = [p for p in [ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "hil" / "README.md", *sorted(ROOT.glob("docs/*.md"))]
        if p.exists()]
SCENARIOS = ROOT / "scenarios"
NUMBERS = {w: i for i, w in enumerate("zero one two three four five six seven eight nine ten eleven twelve".split())}

# Phrases that claim how many models the package has: "all seven models", "all 7 FMUs",
# "the package's seven models", "the Modelica package, seven models".
MODEL_COUNT = re.compile(r"\b(?:all|package's|package,|package\s+has|package\s+holds)"
                         r"\s+(\w+)\s+(?:Modelica\s+)?(?:models|FMUs)\b", re.I)
SILENCE = re.compile(r"\b(\d+(?:\.\d+)?)\s+(ms|s)\s+of\s+silence\b")  # across line breaks, as prose wraps


def number(word: str) -> int | None:
    return int(word) if word.isdigit() else NUMBERS.get(word.lower())


def seconds(value: str, unit: str) -> float:
    return float(value) / (1000.0 if unit == "ms" else 1.0)


def hil_scenarios() -> dict[str, dict]:
    """Each scenario whose bench is the HIL bridge: its timing and device watchdog, defaults filled in
    from the code that applies them (the bridge's Timing, the virtual bench's and the firmware's watchdog)."""
    out = {}
    for path in sorted(SCENARIOS.glob("*.toml")):
        system = tomllib.loads(path.read_text())
        for comp in system.get("components", {}).values():
            if comp.get("component") != "hil.bridge:BenchComponent":
                continue
            par = comp.get("parameters", {})
            timing = par.get("timing", {})
            port = par.get("port")
            device = par.get(port, {}) if port in ("virtual", "emulated") else {}
            default_watchdog = BenchConfig.watchdog_ticks if port == "virtual" else FIRMWARE_WATCHDOG_TICKS
            out[path.stem] = {
                "text": path.read_text(),
                "link_timeout": float(timing.get("link_timeout", Timing.link_timeout)),
                "max_consecutive_misses": int(timing.get("max_consecutive_misses", Timing.max_consecutive_misses)),
                "watchdog_ticks": int(device.get("watchdog_ticks", default_watchdog)),
            }
    return out


def test_the_model_count_in_the_docs_is_the_packages():
    models = model_classes(parse_package(PACKAGE_DIR), PACKAGE_DIR.name)
    claims = [(doc.relative_to(ROOT), m.group(0)) for doc in DOCS for m in MODEL_COUNT.finditer(doc.read_text())
              if number(m.group(1)) is not None]
    wrong = [(doc, phrase) for doc, phrase in claims if number(MODEL_COUNT.match(phrase).group(1)) != len(models)]
    assert claims, "no doc states the model count any more: this test checks nothing (update MODEL_COUNT)"
    assert not wrong, f"the package has {len(models)} models ({', '.join(models)}), but: {wrong}"


def test_hil_readme_table_of_limits_is_the_scenarios():
    scenarios = hil_scenarios()
    assert {"hil_virtual", "hil_emulated", "hil_bench"} <= set(scenarios)
    text = (ROOT / "hil" / "README.md").read_text()
    rows = {m.group(1): m.groups()[1:] for m in re.finditer(
        r"^\| `(\w+)\.toml` \| (\d+(?:\.\d+)?) s \| (\d+) \| (\d+) periods", text, re.M)}
    assert set(rows) == set(scenarios), \
        f"hil/README.md's table of limits lists {sorted(rows)}; the HIL scenarios are {sorted(scenarios)}"
    for name, (timeout, misses, watchdog) in rows.items():
        s = scenarios[name]
        actual = (s["link_timeout"], s["max_consecutive_misses"], s["watchdog_ticks"])
        assert (float(timeout), int(misses), int(watchdog)) == actual, \
            f"hil/README.md says {name}: {timeout} s, {misses} misses, {watchdog} periods; {name}.toml has {actual}"


def test_a_scenarios_comments_quote_its_own_silence_limit_and_the_others():
    scenarios = hil_scenarios()
    for name, s in scenarios.items():
        comments = " ".join(line.lstrip()[1:] for line in s["text"].splitlines() if line.lstrip().startswith("#"))
        for m in SILENCE.finditer(comments):
            assert seconds(*m.groups()) == pytest.approx(s["link_timeout"]), \
                f"{name}.toml's comment says '{m.group(0)}'; its link_timeout is {s['link_timeout']} s"
        for m in re.finditer(r"\b(hil_\w+)'s\s+(\d+(?:\.\d+)?)\s+(ms|s)\b", comments):
            other = scenarios[m.group(1)]
            assert seconds(m.group(2), m.group(3)) == pytest.approx(other["link_timeout"]), \
                f"{name}.toml's comment says '{m.group(0)}'; {m.group(1)}.toml's link_timeout is {other['link_timeout']} s"


def test_silence_limits_quoted_in_the_docs_exist():
    limits = {s["link_timeout"] for s in hil_scenarios().values()} | {Timing.link_timeout}
    quoted = [(doc.relative_to(ROOT), m.group(0), seconds(*m.groups()))
              for doc in DOCS for m in SILENCE.finditer(doc.read_text())]
    assert quoted, "no doc quotes a silence limit any more: this test checks nothing (update SILENCE)"
    wrong = [(doc, phrase) for doc, phrase, value in quoted if not any(value == pytest.approx(x) for x in limits)]
    assert not wrong, f"silence limits in the scenarios and the bridge's default: {sorted(limits)} s; the docs quote {wrong}"


# Phrases that give a frame's size in bytes: "a 37-byte telemetry", "telemetry is 38 bytes",
# "a TELEMETRY (38 bytes on the wire)", "SETPOINT (21 bytes)", "37 telemetry bytes".
FRAME_BYTES = [
    re.compile(r"\b(\d+)-byte\s+(telemetry|setpoint|info)\b", re.I),
    re.compile(r"\b(\d+)\s+(telemetry|setpoint|info)\s+bytes\b", re.I),
    re.compile(r"\b(telemetry|setpoint|info)(?:\s+frame)?\s+(?:is\s+|\()(\d+)\s+bytes\b", re.I),
]


def test_frame_sizes_quoted_in_the_docs_are_the_wire_sizes():
    """Found false once: hil/README.md gave telemetry as 37 bytes and a setpoint as 20, while both go
    out as 38 and 21 with their two 0x00 delimiters (body + 1 COBS byte + 2 delimiters)."""
    from hil.protocol import FRAME_SIZES, MsgType

    wire = {name: FRAME_SIZES[MsgType[name.upper()]] + 3 for name in ("telemetry", "setpoint", "info")}
    quoted = []
    for doc in DOCS:
        text = doc.read_text()
        for pattern in FRAME_BYTES:
            for m in pattern.finditer(text):
                a, b = m.groups()
                name, size = (b, a) if a.isdigit() else (a, b)
                quoted.append((doc.relative_to(ROOT), m.group(0), name.lower(), int(size)))
    assert quoted, "no doc quotes a frame size any more: this test checks nothing (update FRAME_BYTES)"
    wrong = [(doc, phrase) for doc, phrase, name, size in quoted if size != wire[name]]
    assert not wrong, f"frames on the wire, delimiters included: {wire} bytes; the docs quote {wrong}"
