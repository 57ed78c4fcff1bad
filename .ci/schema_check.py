"""Every scenario and slip-zone file the repository ships validates against the JSON Schemas
in assets/ (written by `slipwatch schema`), checked by an independent validator (Python
jsonschema), so editors that validate TOML against them accept what slipwatch accepts.
Usage: python3 schema_check.py [folder…]   (default: maps tests/scenarios tests/fixtures/minimal)"""

import json
import pathlib
import sys
import tomllib

import jsonschema

ROOT = pathlib.Path(__file__).resolve().parent.parent


def validator(name):
    doc = json.loads((ROOT / "assets" / name).read_text())
    cls = jsonschema.validators.validator_for(doc)
    cls.check_schema(doc)
    return cls(doc)


def main(folders):
    scenario, zones = validator("scenario.schema.json"), validator("zones.schema.json")
    problems, counts = [], {"scenario": 0, "zone file": 0}
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.toml")):
            doc = tomllib.loads(path.read_text())
            kind, v = ("scenario", scenario) if "name" in doc else ("zone file", zones)
            counts[kind] += 1
            for e in v.iter_errors(doc):
                where = ".".join(str(p) for p in e.absolute_path) or "(top)"
                shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
                problems.append(f"{shown}: {kind}: {where}: {e.message}")
    for p in problems:
        print(f"schema check: {p}", file=sys.stderr)
    if problems:
        return 1
    print(f"schema check: {counts['scenario']} scenarios and {counts['zone file']} zone files valid")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or ["maps", "tests/scenarios", "tests/fixtures/minimal"]))
